"""Temporary: the old home of the video transport, during the layout change (removed at its end)."""

from auslun_core.drivers.video.advert import VideoStreamInfo, request_video_stream  # noqa: F401
from auslun_core.drivers.video.client import FrameStreamClient  # noqa: F401
from auslun_core.drivers.video.server import FrameStreamServer  # noqa: F401
from auslun_core.drivers.video.wire import *  # noqa: F403

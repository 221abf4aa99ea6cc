"""RTSP relay: re-serve an RTP stream from a loopback UDP port as RTSP, with gst-rtsp-server.

Run by the *system* Python (``/usr/bin/python3``, which has GStreamer's introspection bindings;
the project's virtual environment does not), as :class:`~auslun_core.drivers.video.sender.StreamSender`
does for ``rtsp://`` addresses::

    /usr/bin/python3 rtsp_relay.py --host 127.0.0.1 --port 8554 --path /main.264 --rtp-port 40000 --codec h264

The media factory is shared (one pipeline for all clients): ``udpsrc`` on the RTP port, then
depayload and payload again (``rtph264depay ! rtph264pay`` or the H.265 pair; the SEI frame
stamps pass through), at payload type 96.  It prints ``ready rtsp://HOST:PORT/PATH`` on
standard output once the server is attached, and stops on SIGTERM or SIGINT.  This file imports
only the standard library and ``gi``; it is never imported by the package.
"""

from __future__ import annotations

import argparse
import signal
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--path", required=True)
    ap.add_argument("--rtp-port", type=int, required=True)
    ap.add_argument("--codec", choices=("h264", "h265"), default="h264")
    args = ap.parse_args(argv)

    import gi

    gi.require_version("Gst", "1.0")
    gi.require_version("GstRtspServer", "1.0")
    from gi.repository import GLib, Gst, GstRtspServer

    Gst.init(None)
    enc = "H264" if args.codec == "h264" else "H265"
    pair = "rtph264depay ! h264parse config-interval=-1 ! rtph264pay" if args.codec == "h264" \
        else "rtph265depay ! h265parse config-interval=-1 ! rtph265pay"
    launch = (f"( udpsrc address=127.0.0.1 port={args.rtp_port} buffer-size=2097152 "
              f"caps=\"application/x-rtp,media=video,clock-rate=90000,encoding-name={enc},payload=96\" "
              f"! rtpjitterbuffer latency=0 ! {pair} name=pay0 pt=96 config-interval=-1 )")
    server = GstRtspServer.RTSPServer()
    server.set_address(args.host)
    server.set_service(str(args.port))
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(launch)
    factory.set_shared(True)
    factory.set_latency(0)
    server.get_mount_points().add_factory(args.path, factory)
    if server.attach(None) == 0:
        sys.stderr.write(f"error: cannot listen on {args.host}:{args.port}\n")
        return 1
    loop = GLib.MainLoop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        GLib.unix_signal_add(GLib.PRIORITY_DEFAULT, sig, loop.quit)
    sys.stdout.write(f"ready rtsp://{args.host}:{server.get_bound_port()}{args.path}\n")  # the parent waits for it
    sys.stdout.flush()
    loop.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())

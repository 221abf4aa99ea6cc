// A gamepad (the Gamepad API, polled) read as manual pod-control rates, deg/s, and a resume press.
//
// The mapping is the W3C "standard" gamepad layout's (https://w3c.github.io/gamepad/#remapping),
// the one chromium and firefox give to the common pads (Xbox, DualShock/DualSense, …):
//
// | input                      | pod                                  | full deflection |
// |----------------------------|--------------------------------------|-----------------|
// | left stick left / right    | pan left / right (yaw positive left) | 20 deg/s        |
// | left stick up / down       | tilt up / down (pitch positive down) | 20 deg/s        |
// | d-pad (buttons 12–15)      | pan / tilt, as the on-screen pad     | 10 deg/s        |
// | right trigger (button 7)   | zoom in (HFOV narrower)              | 4 deg/s         |
// | left trigger (button 6)    | zoom out (HFOV wider)                | 4 deg/s         |
// | right stick up / down      | zoom in / out                        | 4 deg/s         |
// | start / menu (button 9)    | resume: the pod back to the mission  | on the press    |
//
// Decisions where the API is silent:
// * dead zone: a stick within DEADZONE of its centre (radial, so a diagonal rest is as quiet as a
//   straight one) and a trigger or right-stick axis below DEADZONE send nothing; beyond it the
//   rate grows linearly from 0, so there is no jump at the edge of the zone;
// * a pad without the standard mapping (mapping '') has only its axes 0 and 1 read (left stick
//   on every pad we know of): its other axes are triggers on some pads, resting at -1, which read
//   as a held zoom;
// * the pod-control rates of keys, on-screen pad and gamepad add up (pod_control.js).

export const DEADZONE = 0.15;
export const STICK_DEG_S = 20;
export const DPAD_DEG_S = 10;
export const ZOOM_DEG_S = 4;
export const RESUME_BUTTON = 9;

const BTN = { zoomOut: 6, zoomIn: 7, up: 12, down: 13, left: 14, right: 15 };

/** The value beyond the dead zone, rescaled to [0, 1]. */
function beyond(m) {
  return m <= DEADZONE ? 0 : Math.min((m - DEADZONE) / (1 - DEADZONE), 1);
}

function button(gp, i) {
  const b = gp.buttons && gp.buttons[i];
  if (!b) return 0;
  return typeof b === 'number' ? b : (b.value || (b.pressed ? 1 : 0));
}

/** What one gamepad asks for: rates [pitch, yaw, hfov] in deg/s (pitch positive down, yaw
 * positive left, hfov positive wider) and whether its resume button is down. */
export function readGamepad(gp) {
  const axes = gp.axes || [];
  const x = Number(axes[0]) || 0;
  const y = Number(axes[1]) || 0;
  const m = Math.hypot(x, y);
  const k = m > 0 ? beyond(m) / m : 0;
  // stick right is +x (pan right: yaw negative), stick down is +y (tilt down: pitch positive)
  const rates = [STICK_DEG_S * k * y, -STICK_DEG_S * k * x, 0];
  if (gp.mapping !== 'standard') return { rates, resume: false };
  const zoomAxis = Number(axes[3]) || 0;  // right stick, up negative: up zooms in
  rates[2] += ZOOM_DEG_S * Math.sign(zoomAxis) * beyond(Math.abs(zoomAxis));
  rates[2] += ZOOM_DEG_S * (beyond(button(gp, BTN.zoomOut)) - beyond(button(gp, BTN.zoomIn)));
  rates[0] += DPAD_DEG_S * ((button(gp, BTN.down) > 0.5) - (button(gp, BTN.up) > 0.5));
  rates[1] += DPAD_DEG_S * ((button(gp, BTN.left) > 0.5) - (button(gp, BTN.right) > 0.5));
  return { rates, resume: button(gp, RESUME_BUTTON) > 0.5 };
}

/** The one-line help of the mapping, for the console's tooltip. */
export const GAMEPAD_HELP = 'gamepad: left stick or d-pad pan and tilt, right trigger or right stick up zoom in, '
  + 'left trigger or right stick down zoom out, start resumes';

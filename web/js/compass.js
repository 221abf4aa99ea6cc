// Compass bearings at the UI edge: the core's angles are counter-clockwise from +x (east) in
// the local ENU frame; the map shows degrees true, clockwise from north (y), 0..360.

// A bearing (deg true, clockwise from north, in [0, 360)) of an angle CCW from east (deg).
export function bearingDeg(ccwFromEastDeg) {
  const b = (90 - ccwFromEastDeg) % 360;
  return b < 0 ? b + 360 : b;
}

// The inverse: an angle counter-clockwise from east (deg, in (-180, 180]) of a compass bearing
// (the form's yaw sector centre; the mission file keeps counter-clockwise from +x).
export function ccwFromBearing(bearingDegTrue) {
  const a = (((90 - bearingDegTrue) % 360) + 360) % 360;
  return a > 180 ? a - 360 : a;
}

// "045° T" (three digits, whole degrees); '–' for a missing angle.
export function bearingText(ccwFromEastDeg) {
  if (typeof ccwFromEastDeg !== 'number' || !isFinite(ccwFromEastDeg)) return '–';
  const b = Math.round(bearingDeg(ccwFromEastDeg)) % 360;
  return `${String(b).padStart(3, '0')}° T`;
}

// The course over ground of a velocity (east, north; m/s) as a bearing text, or '' when slower than minSpeed.
export function courseText(vx, vy, minSpeed = 0.05) {
  if (!(isFinite(vx) && isFinite(vy)) || Math.hypot(vx, vy) < minSpeed) return '';
  return `course ${bearingText(Math.atan2(vy, vx) * 180 / Math.PI)}, ${Math.hypot(vx, vy).toFixed(2)} m/s`;
}

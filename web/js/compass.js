// Compass bearings at the UI edge: the core's angles are counter-clockwise from +x (east) in
// the local ENU frame; the map shows degrees true, clockwise from north (y), 0..360.

// A bearing (deg true, clockwise from north, in [0, 360)) of an angle CCW from east (deg).
export function bearingDeg(ccwFromEastDeg) {
  const b = (90 - ccwFromEastDeg) % 360;
  return b < 0 ? b + 360 : b;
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

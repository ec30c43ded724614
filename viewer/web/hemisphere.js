// Directions on the sample's hemisphere as (θ, φ) in degrees, and the equal-area disk that shows
// them (docs/model.md#the-equal-area-hemisphere-map: r = √2 sin(θ/2)).

const RAD = Math.PI / 180;

// The unit vector, z along the sample's normal.
export function direction(thetaDeg, phiDeg) {
  const t = thetaDeg * RAD, p = phiDeg * RAD;
  return [Math.sin(t) * Math.cos(p), Math.sin(t) * Math.sin(p), Math.max(Math.cos(t), 0)];
}

// Equal-area disk point (x right, y up, unit radius) of a direction, and back.
export function project(thetaDeg, phiDeg) {
  const r = Math.SQRT2 * Math.sin(thetaDeg * RAD / 2);
  return [r * Math.cos(phiDeg * RAD), r * Math.sin(phiDeg * RAD)];
}
export function unproject(x, y) {
  const r = Math.min(Math.hypot(x, y), 1);
  return { theta: 2 * Math.asin(r / Math.SQRT2) / RAD, phi: r > 0 ? Math.atan2(y, x) / RAD : 0 };
}

// In radians.
export function angleBetween(a, b) {
  const u = direction(a.theta, a.phi), v = direction(b.theta, b.phi);
  return Math.acos(Math.min(1, Math.max(-1, u[0] * v[0] + u[1] * v[1] + u[2] * v[2])));
}

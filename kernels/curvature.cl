// The curvature map (maps.cpp "curvature"): the signed mean curvature of z = H(x, y), H in texel
// units, from a least-squares quadratic z = a + b x + c y + d x^2 + e x y + f y^2 over a
// (2 rx + 1) x (2 ry + 1) window, taken at the texel:
//   k = -((1 + Hx^2) Hyy - 2 Hx Hy Hxy + (1 + Hy^2) Hxx) / (2 (1 + Hx^2 + Hy^2)^(3/2)).
// The window is symmetric about its centre, so the host inverts the fit's normal equations once:
//   sp.i[0], sp.i[1]: rx, ry;  sp.p[0..2]: 1 / sum x^2, 1 / sum y^2, 1 / sum x^2 y^2 (b, c, e);
//   sp.p[3..5], sp.p[6..8]: the rows of d and f against (sum z, sum x^2 z, sum y^2 z).
// wrap: the window is centred on the texel; clamp: it is moved inside the map and the fitted
// quadratic is evaluated at the texel. Heights are taken relative to the window's centre, which
// leaves every coefficient but a unchanged and keeps the float sums small.
__kernel void curvature_map(HbGrid g, __global const float* heights, HbSurfaceParams sp,
                            __global float* out) {
  const int col = get_global_id(0), row = get_global_id(1);
  if (col >= g.width || row >= g.height) return;
  const int rx = sp.i[0], ry = sp.i[1];
  const int cx = g.wrap ? col : clamp(col, rx, g.width - 1 - rx);
  const int cy = g.wrap ? row : clamp(row, ry, g.height - 1 - ry);
  const float z0 = texel_height(g, heights, cx, cy);
  float sz = 0.0f, sxz = 0.0f, syz = 0.0f, sxyz = 0.0f, sxxz = 0.0f, syyz = 0.0f;
  for (int dr = -ry; dr <= ry; ++dr) {
    const float y = (float)(-dr);  // +y is up the image
    for (int dc = -rx; dc <= rx; ++dc) {
      const float x = (float)dc;
      const float z = texel_height(g, heights, cx + dc, cy + dr) - z0;
      sz += z;
      sxz += x * z;
      syz += y * z;
      sxyz += x * y * z;
      sxxz += x * x * z;
      syyz += y * y * z;
    }
  }
  const float b = sxz * sp.p[0], c = syz * sp.p[1], e = sxyz * sp.p[2];
  const float d = sp.p[3] * sz + sp.p[4] * sxxz + sp.p[5] * syyz;
  const float f = sp.p[6] * sz + sp.p[7] * sxxz + sp.p[8] * syyz;
  const float ox = (float)(col - cx), oy = (float)(cy - row);
  const float hx = b + 2.0f * d * ox + e * oy, hy = c + e * ox + 2.0f * f * oy;
  // Scaled by s = max(1, |Hx|, |Hy|) so that cliffs up to the engine's height limit (1e18 texel
  // units) never overflow: k = -N' / (2 s g'^(3/2)) with Hx = s a, Hy = s b, u = 1 / s,
  // g' = u^2 + a^2 + b^2, N' = Hyy (u^2 + a^2) - 2 a b Hxy + Hxx (u^2 + b^2).
  const float s = fmax(1.0f, fmax(fabs(hx), fabs(hy)));
  const float a = hx / s, bb = hy / s, u = 1.0f / s;
  const float gs = u * u + a * a + bb * bb;
  const float n = (2.0f * f) * (u * u + a * a) - 2.0f * a * bb * e + (2.0f * d) * (u * u + bb * bb);
  out[row * g.width + col] = -n / (2.0f * s * gs * sqrt(gs));
}

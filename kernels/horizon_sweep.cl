// Horizons by line sweep (METHOD 3; Timonen & Westerholm 2010): exact, unlimited range,
// amortised O(1) per sample. For one azimuth, parallel lines cross the map; each line is walked
// against the azimuth, so the samples already visited are the ones the horizon looks at. The
// upper convex hull of those samples is kept in a stack: pop while the top is on or below the
// chord from the new sample to the one beneath it; the top is then the horizon point.
//
// Frame B: the lines run along B's rows (one sample per B-row, B-column j + s r on line j), so
// the LANES adjacent lines of a work-item read adjacent memory and share one interpolation
// weight per row. B is the map for steep azimuths and its transpose otherwise (host).
// A sample's height is the linear interpolation along the B-row: exact on the bilinear surface.
//
// The hull's top two points stay in registers; deeper points go to a per-line stack in global
// memory (HB_SWEEP_STACK_CAP entries, a ring: a hull deeper than that forgets its farthest
// points).

#ifndef SWEEP_REWALK
#define SWEEP_REWALK 0
#endif

#define STACK_CAP HB_SWEEP_STACK_CAP

#if LANES == 1
#define LANE(v, l) (v)
#define SWEEP_FLOATL(x) convert_float(x)
#else
#define LANE(v, l) ((v)[l])
#define SWEEP_FLOATL(x) HB_CAT(convert_float, LANES)(x)
#endif

// Heights of the work-item's lines at (unwrapped) B-row r. *slot: the first lane's slot
// (B-column of the sample's integer part; wrapped with wrap); *inside: lanes on the map (clamp).
inline floatL sweep_sample(HbGrid b, __global const float* B, int j0, float line_slope, int r,
                           int* slot, floatL* frac, intL* inside) {
  float whole;
  const float f = sweep_fraction(line_slope, (float)r, &whole);
  int col = j0 + (int)whole, row = r;
  *frac = (floatL)(f);
  if (b.wrap) {
    col = wrap_index(col, b.width);
    row = wrap_index(r, b.height);
    *inside = (intL)(-1);
    *slot = col;
  } else {
    *inside = sweep_slot_inside((intL)(col) + SWEEP_INTL(LANE_IOTA), *frac, b.width);
    *slot = col;
    col = clamp(col, -b.guard, b.width - 1);  // in bounds; lanes off the map are masked
    row = clamp(r, 0, b.height - 1);          // the look-ahead runs past the walk's ends
  }
  // B is stored in column strips (host: DeviceBake::upload_heights): strip k holds padded
  // columns [k LANES, k LANES + 2 LANES) of every row, rows contiguous, so a work-item walking
  // down the rows reads memory sequentially (rows of the plain layout are a page apart, which
  // no hardware prefetcher follows; measured 5-8 % faster at 2048^2) and its LANES + 1 samples
  // always lie in one strip.
  const int pc = col + b.guard, k = pc / LANES;
  __global const float* p = B + ((long)(k * b.height + row) * 2 * LANES + (pc - k * LANES));
  const floatL a0 = VLOADL(p), a1 = VLOADL(p + 1);
  return a0 + f * (a1 - a0);
}

// One function on purpose: the hull's top points and the samples loaded ahead stay in registers.
__kernel void sweep_horizons(HbGrid b, HbSweepDirection d, HbSweepChunk ch, HbSlotLayout sl,
                             __global const float* B, __global float2* stack,
                             __global float* slots) {
  const int q0 = get_global_id(0) * LANES;  // this work-item's first line within the launch
  const int j0 = ch.line_begin + q0;
  if (j0 >= ch.line_end) return;
  const intL live = (intL)(j0) + SWEEP_INTL(LANE_IOTA) < ch.line_end;
  const int sigma = ch.walk_sign;
  const float step = ch.step_length;
  slots += 2 * (long)ch.slot_pair * sl.plane;  // long: 16 planes pass 2^31 elements at 11,586²

  int r_first, steps, preroll = 0;
  // Wrap: each lane's own pre-roll, and the walk step at which its line starts (the walk starts
  // as far ahead as the longest of them; shorter lanes stay masked until theirs). So a line's
  // horizons depend on the line alone, not on which lines share its work-item.
  intL lane_preroll = (intL)(0), lane_start = (intL)(0);
  int slot;
  floatL f;
  intL inside;
  if (b.wrap) {
    // Pre-roll: scan ahead of the first output sample until the exact early-exit bound
    // (h_max - h0) / t <= best proves no farther sample can rise above its horizon, lane by
    // lane. Later samples are checked the same way during the walk and, with SWEEP_REWALK, a
    // line is walked again with a longer pre-roll if one is not proven, up to the cap.
    const int r0 = sigma > 0 ? b.height - 1 : 0;
    const floatL h0 = sweep_sample(b, B, j0, d.line_slope, r0, &slot, &f, &inside);
    const floatL bound = b.h_max - h0;
    floatL best = (floatL)(0.0f);  // wrap, unlimited range: theta_h >= 0 (METHOD 3)
    intL open = live;              // lanes whose first output sample is not yet proven
    lane_preroll = (intL)(max(ch.preroll_cap, 1));
    for (int k = 1; k < ch.preroll_cap; ++k) {
      const float t = (float)k * step;
      const floatL h = sweep_sample(b, B, j0, d.line_slope, r0 + sigma * k, &slot, &f, &inside);
      best = fmax(best, (h - h0) / t);
      const intL proven = open && !(bound > best * t);
      lane_preroll = select(lane_preroll, (intL)(k), proven);
      open = open && !proven;
      if (!ANYL(open)) break;
    }
    // At least one period ahead: a sample that is the highest of the walk below h_max can only
    // be proven by a far sample; one period covers the common case (SWEEP_REWALK 1 walks such
    // lines again with doubled pre-rolls until proven, up to the cap).
    lane_preroll = max(lane_preroll, (intL)(min(ch.preroll_min, ch.preroll_cap)));
    lane_preroll = select((intL)(0), lane_preroll, live);
  } else {
    // The rows where some lane's line is on the map: x(r) = j + s r in [0, width - 1].
    const float s = d.line_slope, j_last = (float)min(j0 + LANES, ch.line_end) - 1.0f;
    const float hi_x = (float)(b.width - 1) + SWEEP_SLACK, lo_x = -SWEEP_SLACK;
    float lo = 0.0f, hi = (float)(b.height - 1);
    if (s > 0.0f) {
      lo = fmax(lo, (lo_x - j_last) / s);
      hi = fmin(hi, (hi_x - (float)j0) / s);
    } else if (s < 0.0f) {
      lo = fmax(lo, (hi_x - (float)j0) / s);
      hi = fmin(hi, (lo_x - j_last) / s);
    } else if ((float)j0 > hi_x || j_last < lo_x) {
      return;
    }
    if (lo > hi + 2.0f) return;
    const int r_lo = max(0, (int)floor(lo) - 1), r_hi = min(b.height - 1, (int)ceil(hi) + 1);
    r_first = sigma > 0 ? r_hi : r_lo;
    steps = r_hi - r_lo + 1;
  }

  for (;;) {
    if (b.wrap) {
      int lp[LANES];
      VSTOREL(lane_preroll, lp);
      preroll = 0;
      for (int l = 0; l < LANES; ++l) preroll = max(preroll, lp[l]);
      lane_start = (intL)(preroll);
      lane_start -= lane_preroll;
      r_first = (sigma > 0 ? b.height - 1 : 0) + sigma * preroll;
      steps = preroll + b.height;
    }
#if SWEEP_REWALK
    intL unproven = (intL)(0);
#endif
    // This work-item's stack, contiguous: entry m of lane l at [m * LANES + l].
    __global float2* my_stack = stack + (long)get_global_id(0) * STACK_CAP * LANES;
    floatL top_x = (floatL)(0.0f), top_h = (floatL)(0.0f);
    floatL sec_x = (floatL)(0.0f), sec_h = (floatL)(0.0f);
    intL size = (intL)(0), lost = (intL)(0);  // hull points pushed; the oldest ones forgotten
    // Samples are loaded four steps ahead: their addresses do not depend on the hull, and the
    // branchy hull update otherwise leaves each load's latency exposed.
    int slot1, slot2, slot3, slot4;
    floatL f1, f2, f3, f4;
    intL in1, in2, in3, in4;
    floatL h1 = sweep_sample(b, B, j0, d.line_slope, r_first, &slot1, &f1, &in1);
    floatL h2 = sweep_sample(b, B, j0, d.line_slope, r_first - sigma, &slot2, &f2, &in2);
    floatL h3 = sweep_sample(b, B, j0, d.line_slope, r_first - 2 * sigma, &slot3, &f3, &in3);
    floatL h4 = sweep_sample(b, B, j0, d.line_slope, r_first - 3 * sigma, &slot4, &f4, &in4);
    for (int k = 0; k < steps; ++k) {
      const int r = r_first - sigma * k;
      const floatL h = h1;
      slot = slot1;
      inside = in1;
      h1 = h2;
      slot1 = slot2;
      in1 = in2;
      h2 = h3;
      slot2 = slot3;
      in2 = in3;
      h3 = h4;
      slot3 = slot4;
      in3 = in4;
      h4 = sweep_sample(b, B, j0, d.line_slope, r - 4 * sigma, &slot4, &f4, &in4);
      const intL valid = live && inside && (intL)(k) >= lane_start;
      const float x = (float)k;
      for (;;) {
        // The top is on or below the chord from here to the point beneath it: never needed again.
        const intL pop =
            valid && size - lost >= 2 && (top_h - h) * (x - sec_x) <= (sec_h - h) * (x - top_x);
        if (!ANYL(pop)) break;
        top_x = select(top_x, sec_x, pop);
        top_h = select(top_h, sec_h, pop);
        size = select(size, size - 1, pop);
        // Gather the new second point (lanes that cannot reload keep theirs: the select
        // below). Lanes are read out through one vector store to a private array and written
        // in by constant-index inserts: a vector load of freshly stored scalars, or a vector
        // spilled once per lane, stalls on store forwarding.
        const intL reload = pop && size - lost >= 2;
        int at[LANES];
        floatL gx, gh;
        VSTOREL((size - 2) & (STACK_CAP - 1), at);
#pragma unroll
        for (int l = 0; l < LANES; ++l) {
          const float2 e = my_stack[at[l] * LANES + l];
          LANE(gx, l) = e.x;
          LANE(gh, l) = e.y;
        }
        sec_x = select(sec_x, gx, reload);
        sec_h = select(sec_h, gh, reload);
      }
      // The horizon point: its height and its distance ahead along the line.
      const intL has_top = valid && size - lost >= 1;
      const floatL dist = (x - top_x) * step;
#if SWEEP_REWALK
      const floatL slope = select((floatL)(-INFINITY), (top_h - h) / dist, has_top);
#endif
      const floatL top_out = select((floatL)(-INFINITY), top_h, has_top);
      const floatL dist_out = select((floatL)(1.0f), dist, has_top);

      if (r >= 0 && r < b.height) {
        // Exact only if nothing beyond the walk's start can rise above it (early-exit bound).
#if SWEEP_REWALK
        // (distance from the lane's own start, as if it were walked alone)
        if (b.wrap)
          unproven =
              unproven ||
              (live && b.h_max - h > fmax(slope, 0.0f) * ((x - SWEEP_FLOATL(lane_start)) * step));
#endif
        if (!d.transposed && !ANYL(!valid) && slot + LANES <= b.width) {
          VSTOREL(top_out, slots + slot_index(sl, slot, r));
          VSTOREL(dist_out, slots + sl.plane + slot_index(sl, slot, r));
          if (b.wrap && slot + LANES == b.width) {
            slots[slot_index(sl, -1, r)] = LANE(top_out, LANES - 1);
            slots[sl.plane + slot_index(sl, -1, r)] = LANE(dist_out, LANES - 1);
          }
        } else {
          int ok[LANES];
          float to[LANES], dl[LANES];
          VSTOREL(valid, ok);
          VSTOREL(top_out, to);
          VSTOREL(dist_out, dl);
          for (int l = 0; l < LANES; ++l) {
            if (!ok[l]) continue;
            int c = slot + l;
            if (b.wrap && c >= b.width) c -= b.width;
            // Transposed: B-row r is map column r, the slot's B-column the map row.
            const int i = d.transposed ? slot_index(sl, r, c) : slot_index(sl, c, r);
            slots[i] = to[l];
            slots[sl.plane + i] = dl[l];
            if (b.wrap && c == b.width - 1) {
              const int g = d.transposed ? slot_index(sl, r, -1) : slot_index(sl, -1, r);
              slots[g] = to[l];
              slots[sl.plane + g] = dl[l];
            }
          }
        }
      }

      // Push this sample: the old second point goes to memory, the top becomes the second.
      // Every lane stores: one that does not push writes its own second point to its own slot
      // just above the stored part, which changes nothing.
      const intL spill = valid && size - lost >= 2;
      {
        int at[LANES];
        float sx[LANES], sh[LANES];
        VSTOREL((size - 2) & (STACK_CAP - 1), at);
        VSTOREL(sec_x, sx);
        VSTOREL(sec_h, sh);
        // Component by component: `= (float2)(sx[l], sh[l])` reached Oclgrind 21.10 (LLVM 14) as
        // `store <2 x float> undef` followed by the two element stores, which its
        // --uninitialized check reported once per push (docs/numerics.md, Oclgrind).
        for (int l = 0; l < LANES; ++l) {
          __global float* e = (__global float*)(my_stack + at[l] * LANES + l);
          e[0] = sx[l];
          e[1] = sh[l];
        }
      }
      lost = select(lost, max(lost, size - 1 - STACK_CAP), spill);
      const intL shift = valid && size - lost >= 1;
      sec_x = select(sec_x, top_x, shift);
      sec_h = select(sec_h, top_h, shift);
      top_x = select(top_x, (floatL)(x), valid);
      top_h = select(top_h, h, valid);
      size = select(size, size + 1, valid);
    }
#if SWEEP_REWALK
    // Only the lanes still unproven walk again longer; the others repeat their own walk.
    const intL again = unproven && lane_preroll < ch.preroll_cap;
    if (!b.wrap || !ANYL(again)) break;
    lane_preroll = select(lane_preroll, min(2 * lane_preroll, (intL)(ch.preroll_cap)), again);
#else
    break;
#endif
  }
}

//! The far field's expansion and its remainder bound in f64: the twin of glsl/far_field.glsl
//! and cull.comp's `far_remainder`, where the tests hold the bound against the exact field
//! (docs/many-lights.md, "Far field").
//!
//! For a point light at `y` with diffuse intensity `w`, in front of every tangent plane of a
//! tile, the diffuse term at `p` with unit normal `n` is `k_d w n . F(y - p)`, `F(r) = r h(|r|)`,
//! `h = 1 / q`, `q(rho) = a rho^3 + b rho^2 + c rho`. A tile replaces such lights by the
//! third-order Taylor polynomial of their summed `F` about its box's centre `p0`; the
//! remainder of one light at a pixel `p = p0 + delta` with normal `n` is a 24th of the fourth
//! derivative of `n . F` along `delta` somewhere on the segment,
//! `3 g2 (n.r)|delta|^4 + 12 g2 (n.delta)|delta|^2 (r.delta) + 4 g3 (n.delta)(r.delta)^3 +
//! 6 g3 (n.r)|delta|^2 (r.delta)^2 + g4 (n.r)(r.delta)^4` (`g1 = h' / rho`, `g2 = g1' / rho`,
//! `g3 = g2' / rho`, `g4 = g3' / rho`), which [`remainder`] bounds from the tile's largest
//! `|n . delta|` and `|delta|`, the light's largest `|n . r|` and its distances `rho0`
//! (nearest) and `rho1` (farthest) to the tile's box. (The second-order expansion before it,
//! whose remainder was a sixth of the third derivative, kept 1.6x the lights per pixel on the
//! bench's floor: docs/measurements.md, "What bounds the certified rows".)

use glam::DVec3;

/// Per channel: `F0` (3), `J` (xx yy zz xy xz yz), `H` (xxx yyy zzz xxy xxz xyy yyz xzz yzz
/// xyz), `K` (the third derivative of `F`: xxxx yyyy zzzz xxxy xxxz xyyy yyyz xzzz yzzz xxyy
/// xxzz yyzz xxyz xyyz xyzz): the shaders' FAR_TERMS (a define, `gpu::layout::glsl_defines`).
pub const TERMS: usize = 34;

/// The terms up to `H` (the second-order part): what a group of lights (a hierarchy node)
/// adds to second order ([`group_terms`]; to third, [`group_terms_3`], also `K`).
pub const TERMS_2: usize = 19;

/// `h`, `g1` and `g2` at `rho > 0` for attenuation `(a, b, c)` (far_field.glsl's
/// `far_kernel`).
#[cfg(feature = "lab")]
pub fn kernel(rho: f64, a: f64, b: f64, c: f64) -> (f64, f64, f64) {
    let p = (a * rho + b) * rho + c;
    let h = 1.0 / (rho * p);
    let q1 = (3.0 * a * rho + 2.0 * b) * rho + c;
    let g1 = -q1 / (rho.powi(3) * p * p);
    let n2 = 15.0 * a * a * rho.powi(4)
        + 21.0 * a * b * rho.powi(3)
        + (10.0 * a * c + 8.0 * b * b) * rho * rho
        + 9.0 * b * c * rho
        + 3.0 * c * c;
    let g2 = n2 / (rho.powi(5) * p.powi(3));
    (h, g1, g2)
}

/// `N3 / rho^6` and `N4 / rho^8`: `g3 = g2' / rho = -N3 / (rho^7 p^4)` and
/// `g4 = g3' / rho = N4 / (rho^9 p^5)` (`p = a rho^2 + b rho + c`; sympy), as polynomials in
/// `u = 1 / rho` with coefficients >= 0, so every term of `|g3|` and `|g4|` falls with rho.
#[cfg(feature = "lab")]
fn n3_n4(rho: f64, a: f64, b: f64, c: f64) -> (f64, f64) {
    let u = 1.0 / rho;
    let n3 = [
        105.0 * a.powi(3),
        228.0 * a * a * b,
        105.0 * a * a * c + 177.0 * a * b * b,
        192.0 * a * b * c + 48.0 * b.powi(3),
        63.0 * a * c * c + 87.0 * b * b * c,
        60.0 * b * c * c,
        15.0 * c.powi(3),
    ];
    let n4 = [
        945.0 * a.powi(4),
        2805.0 * a.powi(3) * b,
        1260.0 * a.powi(3) * c + 3315.0 * a * a * b * b,
        3495.0 * a * a * b * c + 1815.0 * a * b.powi(3),
        1134.0 * a * a * c * c + 3198.0 * a * b * b * c + 384.0 * b.powi(4),
        2175.0 * a * b * c * c + 975.0 * b.powi(3) * c,
        540.0 * a * c.powi(3) + 1035.0 * b * b * c * c,
        525.0 * b * c.powi(3),
        105.0 * c.powi(4),
    ];
    // (listed from rho's highest power, which is u's lowest)
    let horner = |k: &[f64]| k.iter().rev().fold(0.0, |acc, x| acc * u + x);
    (horner(&n3), horner(&n4))
}

/// `g3 = g2' / rho` at `rho` (signed, < 0), for the third-order terms.
#[cfg(feature = "lab")]
pub fn kernel_g3(rho: f64, a: f64, b: f64, c: f64) -> f64 {
    let p = (a * rho + b) * rho + c;
    -n3_n4(rho, a, b, c).0 / (rho * p.powi(4))
}

/// `|g2|`, `|g3|` and `|g4|` at `rho` (each a sum of terms falling with rho), for the
/// third-order remainder.
#[cfg(feature = "lab")]
pub fn kernel_magnitudes_4(rho: f64, a: f64, b: f64, c: f64) -> (f64, f64, f64) {
    let (_, _, g2) = kernel(rho, a, b, c);
    let p = (a * rho + b) * rho + c;
    let (n3, n4) = n3_n4(rho, a, b, c);
    (g2.abs(), n3 / (rho * p.powi(4)), n4 / (rho * p.powi(5)))
}

/// `|g1|`, `|g2|` and `|g2'|` at `rho` (each a sum of terms falling with rho).
#[cfg(feature = "lab")]
pub fn kernel_magnitudes(rho: f64, a: f64, b: f64, c: f64) -> (f64, f64, f64) {
    let (_, g1, g2) = kernel(rho, a, b, c);
    let p = (a * rho + b) * rho + c;
    let n3 = 105.0 * a.powi(3) * rho.powi(6)
        + 228.0 * a * a * b * rho.powi(5)
        + (105.0 * a * a * c + 177.0 * a * b * b) * rho.powi(4)
        + (192.0 * a * b * c + 48.0 * b.powi(3)) * rho.powi(3)
        + (63.0 * a * c * c + 87.0 * b * b * c) * rho * rho
        + 60.0 * b * c * c * rho
        + 15.0 * c.powi(3);
    (g1.abs(), g2.abs(), n3 / (rho.powi(6) * p.powi(4)))
}

/// The remainder bound of one light of unit intensity joined to third order (cull_far.glsl's
/// `far_remainder` without its rounding margins, `eq:far-remainder-3`): `nd` and `dm` the tile's largest `|n . delta|`
/// and `|delta|`, `nr` the light's largest `|n . r|` over the segments, `rho0`, `rho1` its
/// nearest and farthest distance to the tile's box.
#[cfg(feature = "lab")]
pub fn remainder(rho0: f64, rho1: f64, nd: f64, dm: f64, nr: f64, att: (f64, f64, f64)) -> f64 {
    remainder_parts_4(rho0, rho1, nd, dm, nr, att).iter().sum()
}

/// The remainder bound of one light of unit intensity joined to second order (F, J, H: its
/// K left out; cull_far.glsl's `far_remainder`, its second-order part, without the rounding
/// margins): a sixth of the third derivative of `n . F` along `delta`,
/// `3 g1 (n.delta)|delta|^2 + 3 g2 ((n.delta)(r.delta)^2 + |delta|^2 (n.r)(r.delta)) +
/// (g2'/rho)(n.r)(r.delta)^3`, bounded like [`remainder`]'s, the two `n . r` terms of opposite
/// sign together.
#[cfg(feature = "lab")]
pub fn remainder_2(rho0: f64, rho1: f64, nd: f64, dm: f64, nr: f64, att: (f64, f64, f64)) -> f64 {
    remainder_parts(rho0, rho1, nd, dm, nr, att).iter().sum()
}

/// The bound before the two `n . r` terms were bounded together (each by its own size), for
/// the test that measures what that gained.
#[cfg(test)]
fn remainder_separate(
    rho0: f64,
    rho1: f64,
    nd: f64,
    dm: f64,
    nr: f64,
    att: (f64, f64, f64),
) -> f64 {
    let (g1, g2, g3) = kernel_magnitudes(rho0, att.0, att.1, att.2);
    let (d2, d3) = (dm * dm, dm * dm * dm);
    (3.0 * g1 * nd * d2
        + 3.0 * g2 * (nd * rho1 * rho1 * d2 + nr * rho1 * d3)
        + g3 / rho0 * nr * rho1.powi(3) * d3)
        / 6.0
}

/// The three terms of [`remainder_2`] (the `g1` one, the `g2` one with `n . delta`, and the
/// `n . r` one), for the tests that scale them.
///
/// The `n . r` terms are `(n.r) s (3 g2 |delta|^2 - C s^2)`, `s = r . delta`, `C = |g2'| / rho`
/// (g2 > 0 > g2'): with `s = sigma rho |delta|`, `|sigma| <= 1`, that is `|delta|^3 (n.r)
/// sigma rho (3 g2 - C rho^2 sigma^2)`, whose positive part is at most
/// `sigma rho1 (3 g2(rho0) - C(rho1) rho0^2 sigma^2)` (largest at `sigma* = sqrt(K1 / (3 K2))`) and whose negative
/// part at most `rho1 (C(rho0) rho1^2 - 3 g2(rho1))` (at sigma = 1): the two opposite-signed
/// terms are bounded together, not each by its own size.
#[cfg(feature = "lab")]
fn remainder_parts(
    rho0: f64,
    rho1: f64,
    nd: f64,
    dm: f64,
    nr: f64,
    att: (f64, f64, f64),
) -> [f64; 3] {
    let (g1, g2, g3) = kernel_magnitudes(rho0, att.0, att.1, att.2);
    let (_, g2_far, g3_far) = kernel_magnitudes(rho1, att.0, att.1, att.2);
    let (d2, d3) = (dm * dm, dm * dm * dm);
    let k1 = 3.0 * g2;
    let k2 = g3_far / rho1 * rho0 * rho0;
    let sigma = if k2 > 0.0 {
        (k1 / (3.0 * k2)).sqrt().min(1.0)
    } else {
        1.0
    };
    let positive = sigma * (k1 - k2 * sigma * sigma);
    let negative = g3 / rho0 * rho1 * rho1 - 3.0 * g2_far;
    let t = positive.max(negative).max(0.0);
    [
        3.0 * g1 * nd * d2 / 6.0,
        3.0 * g2 * nd * rho1 * rho1 * d2 / 6.0,
        nr * rho1 * t * d3 / 6.0,
    ]
}

/// The two terms of [`remainder`]: the fourth derivative's `n . r` terms and its
/// `n . delta` terms. With `r . delta = sigma rho |delta|`, `|sigma| <= 1`, they are
/// `(n.r) |delta|^4 B` and `(n.delta) |delta|^3 rho C`,
/// `B = 3 g2 + 6 g3 rho^2 sigma^2 + g4 rho^4 sigma^4`, `C = sigma (12 g2 + 4 g3 rho^2 sigma^2)`,
/// and since `g3 < 0 < g2, g4` the terms of each partly cancel: each is bounded as a whole over
/// `sigma`, its positive and negative parts with the magnitudes at `rho0` (largest) or
/// `rho1` (smallest) as each sign needs and the powers of rho at `rho1` or `rho0`. For inverse
/// square falloff, `|B| <= 360 / rho^7` where its terms' sizes sum to 1,620 (`far_max_b`).
/// Factor: `(nr dm^4 max|B| + nd dm^3 rho1 max|C|) / 24`.
#[cfg(feature = "lab")]
fn remainder_parts_4(
    rho0: f64,
    rho1: f64,
    nd: f64,
    dm: f64,
    nr: f64,
    att: (f64, f64, f64),
) -> [f64; 2] {
    let (b, c) = quartic_bounds(rho0, rho1, att);
    let d3 = dm * dm * dm;
    [nr * d3 * dm * b / 24.0, nd * d3 * rho1 * c / 24.0]
}

/// `max |B|` and `max |C|` of `remainder_parts_4` from `(|g2|, |g3|, |g4|)` at `rho0`
/// (`near`) and `rho1` (`far`) (cull_far.glsl's `far_max_b`, `far_max_c`).
#[cfg(feature = "lab")]
pub fn quartic_factors(
    near: (f64, f64, f64),
    far: (f64, f64, f64),
    rho0: f64,
    rho1: f64,
) -> (f64, f64) {
    let (r0s, r1s) = (rho0 * rho0, rho1 * rho1);
    // B <= P(x) = 3 g2(rho0) - 6 |g3(rho1)| rho0^2 x + g4(rho0) rho1^4 x^2 (x = sigma^2, convex:
    // largest at x = 0 or 1); -B <= N(x) = 6 |g3(rho0)| rho1^2 x - 3 g2(rho1) - g4(rho1) rho0^4 x^2
    // (concave: largest at its vertex or x = 1)
    let (p0, p1, p2) = (3.0 * near.0, 6.0 * far.1 * r0s, near.2 * r1s * r1s);
    let positive = p0.max(p0 - p1 + p2);
    let (n0, n1, n2) = (3.0 * far.0, 6.0 * near.1 * r1s, far.2 * r0s * r0s);
    let x = if n2 > 0.0 { (n1 / (2.0 * n2)).min(1.0) } else { 1.0 };
    let negative = n1 * x - n0 - n2 * x * x;
    let b = positive.max(negative).max(0.0);
    // C <= sigma (12 g2(rho0) - 4 |g3(rho1)| rho0^2 sigma^2) (largest at sigma* or 1);
    // -C <= sigma (4 |g3(rho0)| rho1^2 sigma^2 - 12 g2(rho1)) (largest at sigma = 1)
    let (k1, k2) = (12.0 * near.0, 4.0 * far.1 * r0s);
    let sigma = if k2 > 0.0 { (k1 / (3.0 * k2)).sqrt().min(1.0) } else { 1.0 };
    let c_pos = sigma * (k1 - k2 * sigma * sigma);
    let c_neg = 4.0 * near.1 * r1s - 12.0 * far.0;
    (b, c_pos.max(c_neg).max(0.0))
}

/// `max |B|` and `max |C|` termwise, `3 |g2| + 6 |g3| rho^2 + |g4| rho^4` and
/// `12 |g2| + 4 |g3| rho^2` at `rho0`, which bound them over all of `[rho0, oo)` where each
/// term falls with rho: `|g2|` always, `|g3| rho^2 = n3(u) rho / p^4` and
/// `|g4| rho^4 = n4(u) rho^3 / p^5` where `7 a rho^2 + 2 b rho - 3 c > 0` (cull_far.glsl's
/// `far_quartic`); `None` elsewhere. Far tighter than [`quartic_factors`] where `rho1 / rho0`
/// is not near 1, as for a node's box against a tile's.
#[cfg(feature = "lab")]
pub fn quartic_factors_termwise(rho0: f64, att: (f64, f64, f64)) -> Option<(f64, f64)> {
    let (a, b, c) = att;
    let falls = (7.0 * a * rho0 + 2.0 * b) * rho0 - 3.0 * c;
    if falls.is_nan() || falls <= 0.0 {
        return None;
    }
    let (g2, g3, g4) = kernel_magnitudes_4(rho0, a, b, c);
    let r2 = rho0 * rho0;
    Some((3.0 * g2 + 6.0 * g3 * r2 + g4 * r2 * r2, 12.0 * g2 + 4.0 * g3 * r2))
}

/// The least of [`quartic_factors`] and [`quartic_factors_termwise`] over `[rho0, rho1]`.
#[cfg(feature = "lab")]
pub fn quartic_bounds(rho0: f64, rho1: f64, att: (f64, f64, f64)) -> (f64, f64) {
    let near = kernel_magnitudes_4(rho0, att.0, att.1, att.2);
    let far = kernel_magnitudes_4(rho1, att.0, att.1, att.2);
    let (b, c) = quartic_factors(near, far, rho0, rho1);
    match quartic_factors_termwise(rho0, att) {
        Some((tb, tc)) => (b.min(tb), c.min(tc)),
        None => (b, c),
    }
}

/// The expansion terms of one light at `r0 = y - p0` (far_field.glsl's `far_accumulate`):
/// `F`, `J`, `H` and `K`, the third derivative of `F`,
/// `K_ajkl = g1 (d_aj d_kl + d_ak d_jl + d_al d_jk) + g2 (d_aj r_k r_l + ..., 6 terms) +
/// g3 r_a r_j r_k r_l` (`d` Kronecker's delta; fully symmetric, as `F` is a gradient).
#[cfg(feature = "lab")]
pub fn terms(r: DVec3, a: f64, b: f64, c: f64) -> [f64; TERMS] {
    let rho = r.length();
    let (h, g1, g2) = kernel(rho, a, b, c);
    let g3 = kernel_g3(rho, a, b, c);
    let (x, y, z) = (r.x, r.y, r.z);
    let mut t = [0.0; TERMS];
    t[..TERMS_2].copy_from_slice(&[
        x * h,
        y * h,
        z * h,
        h + g1 * x * x,
        h + g1 * y * y,
        h + g1 * z * z,
        g1 * x * y,
        g1 * x * z,
        g1 * y * z,
        3.0 * g1 * x + g2 * x * x * x,
        3.0 * g1 * y + g2 * y * y * y,
        3.0 * g1 * z + g2 * z * z * z,
        g1 * y + g2 * x * x * y,
        g1 * z + g2 * x * x * z,
        g1 * x + g2 * x * y * y,
        g1 * z + g2 * y * y * z,
        g1 * x + g2 * x * z * z,
        g1 * y + g2 * y * z * z,
        g2 * x * y * z,
    ]);
    let r = [x, y, z];
    for (k, idx) in K_COMPONENTS.iter().enumerate() {
        t[TERMS_2 + k] = k_component(*idx, r, g1, g2, g3);
    }
    t
}

/// The axes of `K`'s 15 components, in [`terms`]' order.
#[cfg(feature = "lab")]
const K_COMPONENTS: [[usize; 4]; 15] = [
    [0, 0, 0, 0],
    [1, 1, 1, 1],
    [2, 2, 2, 2],
    [0, 0, 0, 1],
    [0, 0, 0, 2],
    [0, 1, 1, 1],
    [1, 1, 1, 2],
    [0, 2, 2, 2],
    [1, 2, 2, 2],
    [0, 0, 1, 1],
    [0, 0, 2, 2],
    [1, 1, 2, 2],
    [0, 0, 1, 2],
    [0, 1, 1, 2],
    [0, 1, 2, 2],
];

/// `K_ijkl` at `r` ([`terms`]).
#[cfg(feature = "lab")]
fn k_component([i, j, k, l]: [usize; 4], r: [f64; 3], g1: f64, g2: f64, g3: f64) -> f64 {
    let d = |p: usize, q: usize| if p == q { 1.0 } else { 0.0 };
    g1 * (d(i, j) * d(k, l) + d(i, k) * d(j, l) + d(i, l) * d(j, k))
        + g2 * (d(i, j) * r[k] * r[l]
            + d(i, k) * r[j] * r[l]
            + d(i, l) * r[j] * r[k]
            + d(j, k) * r[i] * r[l]
            + d(j, l) * r[i] * r[k]
            + d(k, l) * r[i] * r[j])
        + g3 * r[i] * r[j] * r[k] * r[l]
}

/// Index of `K_ajkl` in [`terms`] (symmetric): by how many of each axis it holds.
#[cfg(feature = "lab")]
pub fn k_index(a: usize, j: usize, k: usize, l: usize) -> usize {
    let mut n = [0usize; 3];
    for i in [a, j, k, l] {
        n[i] += 1;
    }
    let at = K_COMPONENTS
        .iter()
        .position(|c| {
            let mut m = [0usize; 3];
            for i in c {
                m[*i] += 1;
            }
            m == n
        })
        .unwrap_or(0);
    TERMS_2 + at
}

/// `n . T(p0 + d)` for summed terms `t` (far_field.glsl's `far_dot`, `eq:far-expansion`).
#[cfg(feature = "lab")]
pub fn evaluate(t: &[f64; TERMS], d: DVec3, n: DVec3) -> f64 {
    let [f0, f1, f2, jxx, jyy, jzz, jxy, jxz, jyz, hxxx, hyyy, hzzz, hxxy, hxxz, hxyy, hyyz, hxzz, hyzz, hxyz] =
        [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18].map(|k| t[k]);
    let (dx, dy, dz) = (d.x, d.y, d.z);
    let tx = f0 - (jxx * dx + jxy * dy + jxz * dz)
        + 0.5 * (hxxx * dx * dx + hxyy * dy * dy + hxzz * dz * dz)
        + (hxxy * dx * dy + hxxz * dx * dz + hxyz * dy * dz);
    let ty = f1 - (jxy * dx + jyy * dy + jyz * dz)
        + 0.5 * (hxxy * dx * dx + hyyy * dy * dy + hyzz * dz * dz)
        + (hxyy * dx * dy + hxyz * dx * dz + hyyz * dy * dz);
    let tz = f2 - (jxz * dx + jyz * dy + jzz * dz)
        + 0.5 * (hxxz * dx * dx + hyyz * dy * dy + hzzz * dz * dz)
        + (hxyz * dx * dy + hxzz * dx * dz + hyzz * dy * dz);
    // - 1/6 K[n, d, d, d]
    let (nv, dv) = (n.to_array(), d.to_array());
    let mut cubic = 0.0;
    for a in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                for l in 0..3 {
                    cubic += t[k_index(a, j, k, l)] * nv[a] * dv[j] * dv[k] * dv[l];
                }
            }
        }
    }
    n.x * tx + n.y * ty + n.z * tz - cubic / 6.0
}

/// The exact `n . F(y - p)` (no clamp: the far field holds only lights in front).
#[cfg(feature = "lab")]
pub fn exact(y: DVec3, p: DVec3, n: DVec3, a: f64, b: f64, c: f64) -> f64 {
    let r = y - p;
    let (h, _, _) = kernel(r.length(), a, b, c);
    n.dot(r) * h
}

/// A group of lights (a node of the light hierarchy) about a centre `Y`: the summed weight
/// `w`, the first and second moments of the offsets `s_i = y_i - Y`, and the sums of
/// `|s_i|^k` (k = 1, 2, 3) that bound the remainder ([`group_remainder`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments {
    pub w: f64,
    pub s1: DVec3,
    /// `sum w s s^T`: xx yy zz xy xz yz.
    pub m2: [f64; 6],
    /// `sum w |s|`, `sum w |s|^2`, `sum w |s|^3`.
    pub abs: [f64; 3],
}

impl Moments {
    /// The moments of the lights `(y_i, w_i)` about `centre`.
    #[cfg(feature = "lab")]
    pub fn of(centre: DVec3, lights: impl IntoIterator<Item = (DVec3, f64)>) -> Moments {
        let mut m = Moments::default();
        for (y, w) in lights {
            m.add(y - centre, w);
        }
        m
    }

    /// Adds a light of weight `w` at offset `s` from the centre.
    pub fn add(&mut self, s: DVec3, w: f64) {
        let l = s.length();
        self.w += w;
        self.s1 += w * s;
        let xx = [
            s.x * s.x,
            s.y * s.y,
            s.z * s.z,
            s.x * s.y,
            s.x * s.z,
            s.y * s.z,
        ];
        for (k, v) in xx.iter().enumerate() {
            self.m2[k] += w * v;
        }
        self.abs[0] += w * l;
        self.abs[1] += w * l * l;
        self.abs[2] += w * l * l * l;
    }
}

/// Index of `J_aj` in [`terms`] (symmetric).
#[cfg(feature = "lab")]
pub fn j_index(a: usize, j: usize) -> usize {
    const J: [[usize; 3]; 3] = [[3, 6, 7], [6, 4, 8], [7, 8, 5]];
    J[a][j]
}

/// Index of `H_ajk` in [`terms`] (symmetric): by how many of each axis it holds.
#[cfg(feature = "lab")]
pub fn h_index(a: usize, j: usize, k: usize) -> usize {
    let mut n = [0usize; 3];
    for i in [a, j, k] {
        n[i] += 1;
    }
    match n {
        [3, 0, 0] => 9,
        [0, 3, 0] => 10,
        [0, 0, 3] => 11,
        [2, 1, 0] => 12,
        [2, 0, 1] => 13,
        [1, 2, 0] => 14,
        [0, 2, 1] => 15,
        [1, 0, 2] => 16,
        [0, 1, 2] => 17,
        _ => 18,
    }
}

/// The expansion terms of a group of lights with moments `m` about its centre `Y`, at
/// `r0 = Y - p0` (cull.comp's `node_accumulate`, `eq:far-group`): the second-order Taylor
/// polynomial of `sum_i w_i F(r0 + s_i - delta)` in `e_i = s_i - delta`, which, summed, is
/// a local expansion with
/// `F0 = W F + J S1 + 1/2 H : M2`, `J' = W J + H S1`, `H' = W H` (F, J, H at r0).
#[cfg(feature = "lab")]
pub fn group_terms(r0: DVec3, m: &Moments, a: f64, b: f64, c: f64) -> [f64; TERMS] {
    let g = terms(r0, a, b, c);
    let s1 = m.s1.to_array();
    let m2 = |j: usize, k: usize| m.m2[j_index(j, k) - 3];
    let mut t = [0.0; TERMS];
    for a in 0..3 {
        let mut f = m.w * g[a];
        for j in 0..3 {
            f += g[j_index(a, j)] * s1[j];
            for k in 0..3 {
                f += 0.5 * g[h_index(a, j, k)] * m2(j, k);
            }
        }
        t[a] = f;
    }
    for (a, j) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)] {
        let mut v = m.w * g[j_index(a, j)];
        for (k, s) in s1.iter().enumerate() {
            v += g[h_index(a, j, k)] * s;
        }
        t[j_index(a, j)] = v;
    }
    for k in 9..TERMS_2 {
        t[k] = m.w * g[k];
    }
    t
}

/// The remainder bound of a group (cull.comp's `node_remainder` without its rounding margins,
/// `eq:far-group-remainder`). The third derivative of `n . F` along `e` is
/// `3 g1 (n.e)|e|^2 + 3 g2 ((n.e)(r.e)^2 + |e|^2 (n.r)(r.e)) + (g2'/rho)(n.r)(r.e)^3`, so per
/// light it is at most `|e|^2 (3 |g1| + 3 |g2| rho1^2) ne + |e|^3 nr rho1 (3 |g2| + |g2'| rho1)`
/// with `ne >= |n . e|` (`|n . s| + |n . delta|`: `ns + nd`), `|e| <= |s| + dm`; summed with
/// the weights through the moments `sum w (|s| + dm)^k`. `rho0`, `rho1`: nearest and
/// farthest distance between the group's box and the tile's.
#[cfg(feature = "lab")]
pub fn group_remainder(
    rho0: f64,
    rho1: f64,
    ne: f64,
    dm: f64,
    nr: f64,
    m: &Moments,
    att: (f64, f64, f64),
) -> f64 {
    let k = kernel_magnitudes(rho0, att.0, att.1, att.2);
    group_remainder_with(k, rho1, ne, dm, nr, m)
}

/// [`group_remainder`] with `kernel_magnitudes(rho0, ..)` given (`k`), for callers that
/// bound several groups (channels) at one distance.
#[cfg(feature = "lab")]
pub fn group_remainder_with(
    k: (f64, f64, f64),
    rho1: f64,
    ne: f64,
    dm: f64,
    nr: f64,
    m: &Moments,
) -> f64 {
    let (g1, g2, g3) = k;
    let [m1, m2, m3] = m.abs;
    let e2 = m2 + 2.0 * dm * m1 + dm * dm * m.w;
    let e3 = m3 + 3.0 * dm * m2 + 3.0 * dm * dm * m1 + dm.powi(3) * m.w;
    ((3.0 * g1 + 3.0 * g2 * rho1 * rho1) * ne * e2 + nr * rho1 * (3.0 * g2 + g3 * rho1) * e3) / 6.0
}

/// The axes of `H`'s 10 components, in the terms' order (xxx yyy zzz xxy xxz xyy yyz xzz yzz
/// xyz): also the order of [`Moments3::m3`].
const H_COMPONENTS: [[usize; 3]; 10] = [
    [0, 0, 0],
    [1, 1, 1],
    [2, 2, 2],
    [0, 0, 1],
    [0, 0, 2],
    [0, 1, 1],
    [1, 1, 2],
    [0, 2, 2],
    [1, 2, 2],
    [0, 1, 2],
];

/// A group's moments to third order (a hierarchy node's, gpu/tree.rs, for the third-order
/// group expansion, `eq:far-group-3`): its [`Moments`], the third moments `sum w s_j s_k s_l`
/// (in `H`'s order: xxx yyy zzz xxy xxz xyy yyz xzz yzz xyz) and `sum w |s|^4`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Moments3 {
    pub m: Moments,
    pub m3: [f64; 10],
    pub abs4: f64,
}

impl Moments3 {
    /// The moments of the lights `(y_i, w_i)` about `centre`.
    pub fn of(centre: DVec3, lights: impl IntoIterator<Item = (DVec3, f64)>) -> Moments3 {
        let mut m = Moments3::default();
        for (y, w) in lights {
            let s = y - centre;
            m.m.add(s, w);
            let v = s.to_array();
            for (k, [a, j, l]) in H_COMPONENTS.iter().enumerate() {
                m.m3[k] += w * v[*a] * v[*j] * v[*l];
            }
            m.abs4 += w * s.length_squared() * s.length_squared();
        }
        m
    }
}

/// The third-order expansion terms of a group with moments `mo` about its centre `Y`, at
/// `r0 = Y - p0`: the Taylor polynomial of `sum_i w_i F(r0 + s_i - delta)` to third order in
/// `e_i = s_i - delta`, collected in `delta` (the multipole-to-local step of [`group_terms`]
/// one order up): `F0 = W F + J S1 + 1/2 H : M2 + 1/6 K : M3`, `J' = W J + H S1 + 1/2 K : M2`,
/// `H' = W H + K S1`, `K' = W K` ([`evaluate`] reads them as one light's).
#[cfg(feature = "lab")]
pub fn group_terms_3(r0: DVec3, mo: &Moments3, a: f64, b: f64, c: f64) -> [f64; TERMS] {
    // The second order's terms, and what K adds to each: K : M3 / 6 to F0, K : M2 / 2 to J',
    // K S1 to H', and W K itself.
    let mut t = group_terms(r0, &mo.m, a, b, c);
    let g = terms(r0, a, b, c);
    let m = &mo.m;
    let s1 = m.s1.to_array();
    let m2 = |j: usize, k: usize| m.m2[j_index(j, k) - 3];
    let m3 = |j: usize, k: usize, l: usize| mo.m3[h_index(j, k, l) - 9];
    for a in 0..3 {
        for j in 0..3 {
            for k in 0..3 {
                for l in 0..3 {
                    t[a] += g[k_index(a, j, k, l)] * m3(j, k, l) / 6.0;
                }
            }
        }
    }
    for (a, j) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)] {
        for k in 0..3 {
            for l in 0..3 {
                t[j_index(a, j)] += 0.5 * g[k_index(a, j, k, l)] * m2(k, l);
            }
        }
    }
    for [a, j, k] in H_COMPONENTS {
        for (l, s) in s1.iter().enumerate() {
            t[h_index(a, j, k)] += g[k_index(a, j, k, l)] * s;
        }
    }
    for k in TERMS_2..TERMS {
        t[k] = m.w * g[k];
    }
    t
}

/// The remainder bound of [`group_terms_3`]: a 24th of the fourth derivative of `n . F` along
/// `e`, per light `|e|^4 nr max|B| + |e|^3 ne rho1 max|C|` (one light's
/// [`quartic_factors`], `e` in place of `delta`: every point `r0 + t e` lies between the
/// group's box and the tile's), `|e| <= |s| + dm`, summed through the moments
/// `sum w (|s| + dm)^k` (k = 3, 4).
#[cfg(feature = "lab")]
pub fn group_remainder_3(
    rho0: f64,
    rho1: f64,
    ne: f64,
    dm: f64,
    nr: f64,
    mo: &Moments3,
    att: (f64, f64, f64),
) -> f64 {
    let (b, c) = quartic_bounds(rho0, rho1, att);
    let m = &mo.m;
    let [a1, a2, a3] = m.abs;
    let e3 = a3 + 3.0 * dm * a2 + 3.0 * dm * dm * a1 + dm.powi(3) * m.w;
    let e4 = mo.abs4 + 4.0 * dm * a3 + 6.0 * dm * dm * a2 + 4.0 * dm.powi(3) * a1 + dm.powi(4) * m.w;
    (nr * e4 * b + ne * e3 * rho1 * c) / 24.0
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::rng::SeededRng;

    /// The attenuations the random cases cycle through (inverse square, the bench's, linear,
    /// mixed).
    const ATTENUATIONS: [(f64, f64, f64); 4] = [
        (1.0, 0.0, 0.0),
        (1.0, 0.0, 1.0),
        (0.0, 1.0, 1.0),
        (0.3, 0.7, 0.2),
    ];

    /// A random unit vector.
    fn unit(rng: &mut SeededRng) -> DVec3 {
        rng.in_box(DVec3::splat(-1.0), DVec3::ONE)
            .try_normalize()
            .unwrap_or(DVec3::Y)
    }

    /// A tile's pixels as a patch of a plane (flat or bent) sees them, and what the bounds
    /// reduce over them.
    struct Patch {
        pixels: Vec<(DVec3, DVec3)>,
        lo: DVec3,
        hi: DVec3,
        nlo: DVec3,
        nhi: DVec3,
        c: DVec3,
        nd: f64,
        dm: f64,
    }

    /// 16 pixels (the corners, then random points) of the patch at `o` with normal `m`, sides
    /// `s1`, `s2` and bend `kappa`.
    fn patch(rng: &mut SeededRng, o: DVec3, m: DVec3, s1: f64, s2: f64, kappa: f64) -> Patch {
        let e1 = m.any_orthonormal_vector();
        let e2 = m.cross(e1);
        let pixels: Vec<(DVec3, DVec3)> = (0..16)
            .map(|j| {
                let (u, v) = if j < 4 {
                    ((j % 2) as f64, (j / 2) as f64)
                } else {
                    (rng.unit(), rng.unit())
                };
                let (x, y) = ((u - 0.5) * s1, (v - 0.5) * s2);
                let p = o + x * e1 + y * e2 + 0.5 * kappa * (x * x + y * y) * m;
                (p, (m - kappa * (x * e1 + y * e2)).normalize())
            })
            .collect();
        let fold = |f: fn(DVec3, DVec3) -> DVec3, start: f64, normals: bool| {
            pixels.iter().fold(DVec3::splat(start), |a, q| {
                f(a, if normals { q.1 } else { q.0 })
            })
        };
        let (lo, hi) = (
            fold(DVec3::min, f64::MAX, false),
            fold(DVec3::max, f64::MIN, false),
        );
        let (nlo, nhi) = (
            fold(DVec3::min, f64::MAX, true),
            fold(DVec3::max, f64::MIN, true),
        );
        let c = 0.5 * (lo + hi);
        let nd = pixels
            .iter()
            .map(|q| q.1.dot(q.0 - c).abs())
            .fold(0.0, f64::max);
        let dm = pixels
            .iter()
            .map(|q| (q.0 - c).length())
            .fold(0.0, f64::max);
        Patch {
            pixels,
            lo,
            hi,
            nlo,
            nhi,
            c,
            nd,
            dm,
        }
    }

    /// Random tiles (patches of planes, flat or bent, as a tile's pixels see them), lights in
    /// front of them and the patches' own points and normals: the largest ratio of the
    /// measured remainder (f64) to its bound, its three terms scaled by `keep`, over `cases`.
    fn worst_ratio(keep: [f64; 2], cases: usize) -> f64 {
        worst_ratio_of(3, &keep, cases)
    }

    /// [`worst_ratio`] for the expansion to `order` 2 (K left out, [`remainder_parts`]'s three
    /// terms) or 3 ([`remainder_parts_4`]'s two).
    fn worst_ratio_of(order: u32, keep: &[f64], cases: usize) -> f64 {
        let mut rng = SeededRng::new(7);
        let mut worst = 0.0f64;
        for k in 0..cases {
            // a patch: origin o, axes e1, e2 (sides up to 0.5), normal m, bend kappa
            let o = rng.in_box(DVec3::splat(-3.0), DVec3::splat(3.0));
            let m = unit(&mut rng);
            let (s1, s2) = (0.02 + 0.5 * rng.unit(), 0.02 + 0.5 * rng.unit());
            let kappa = if k % 3 == 0 { 0.0 } else { 2.0 * rng.unit() };
            let Patch {
                pixels,
                lo,
                hi,
                nlo,
                nhi,
                c,
                nd,
                dm,
            } = patch(&mut rng, o, m, s1, s2, kappa);
            let att = ATTENUATIONS[k % 4];
            // a light in front of the patch, at 1 to 8 patch sizes
            let dir = (m + 0.9 * unit(&mut rng)).normalize();
            let y = o + dir * (s1.max(s2) * (1.0 + 15.0 * rng.unit()) + 0.2);
            if pixels.iter().any(|q| q.1.dot(y - q.0) <= 0.0) {
                continue;
            }
            let gap = (lo - y).max(y - hi).max(DVec3::ZERO);
            let (rho0, rho1) = (gap.length(), (y - lo).abs().max((y - hi).abs()).length());
            if rho0 <= 0.0 {
                continue;
            }
            let vc = y - c;
            let (a, b) = (nlo * vc, nhi * vc);
            let (ilo, ihi) = (a.min(b).element_sum(), a.max(b).element_sum());
            let nr = ilo.abs().max(ihi.abs()) + nd;
            let parts: Vec<f64> = if order == 2 {
                remainder_parts(rho0, rho1, nd, dm, nr, att).to_vec()
            } else {
                remainder_parts_4(rho0, rho1, nd, dm, nr, att).to_vec()
            };
            let bound: f64 = parts.iter().zip(keep).map(|(p, k)| p * k).sum();
            let mut t = terms(y - c, att.0, att.1, att.2);
            if order == 2 {
                t[TERMS_2..].fill(0.0);
            }
            for (p, n) in &pixels {
                let e = (exact(y, *p, *n, att.0, att.1, att.2) - evaluate(&t, *p - c, *n)).abs();
                worst = worst.max(e / bound);
            }
        }
        worst
    }

    #[test]
    fn the_expansion_is_the_taylor_polynomial() {
        // at the centre it is exact; nearby its error falls like |delta|^4 (third order)
        let (y, p0) = (DVec3::new(3.0, 1.0, -2.0), DVec3::ZERO);
        for n in [DVec3::Y, DVec3::new(0.48, 0.6, 0.64)] {
            for (a, b, c) in ATTENUATIONS {
                let t = terms(y - p0, a, b, c);
                let e0 = (evaluate(&t, DVec3::ZERO, n) - exact(y, p0, n, a, b, c)).abs();
                assert!(e0 < 1e-15, "{e0}");
                let d = DVec3::new(0.3, -0.2, 0.1);
                let e1 = (evaluate(&t, d, n) - exact(y, p0 + d, n, a, b, c)).abs();
                let e2 = (evaluate(&t, d / 2.0, n) - exact(y, p0 + d / 2.0, n, a, b, c)).abs();
                let order = (e1 / e2).log2();
                assert!((3.7..4.3).contains(&order), "error order {order} ({a} {b} {c})");
            }
        }
    }

    #[test]
    fn the_remainder_bound_holds_and_an_eighth_of_it_does_not() {
        let r = worst_ratio([1.0; 2], 6000);
        println!("worst measured remainder / bound: {r}");
        assert!(r <= 1.0, "measured remainder {r} x its bound");
        // The bound is not vacuous: a fraction of it is exceeded somewhere (so a slip of a
        // power of rho, or a large term lost, fails here). By its triangle inequalities it
        // is several times the worst measured remainder, so merely halving it would not
        // show: each term is derived, not fitted, in the docs.
        let tenth = worst_ratio([0.1; 2], 6000);
        assert!(tenth > 1.0, "a tenth of the bound still holds ({tenth})");
        // The n . r terms carry it (the n . delta ones are derived, and small on these
        // patches: without them the worst ratio moves from 0.145 to 0.149).
        let nd_only = worst_ratio([0.0, 1.0], 6000);
        assert!(nd_only > 1.0, "the n . delta terms alone still hold ({nd_only})");
    }

    #[test]
    fn the_second_order_remainder_bound_holds_and_an_eighth_of_it_does_not() {
        // (the bound of a light that joins without its K terms: cull_far.glsl takes the
        // cheaper of the two orders)
        let r = worst_ratio_of(2, &[1.0; 3], 6000);
        println!("worst measured remainder / bound (second order): {r}");
        assert!(r <= 1.0, "measured remainder {r} x its bound");
        let eighth = worst_ratio_of(2, &[0.125; 3], 6000);
        assert!(eighth > 1.0, "an eighth of the bound still holds ({eighth})");
        let g1_only = worst_ratio_of(2, &[1.0, 0.0, 0.0], 6000);
        assert!(g1_only > 1.0, "the g1 term alone still holds ({g1_only})");
        // Bounding the opposite-signed n . r terms together is tighter than each alone: on a
        // flat floor tile (nd = 0) under lights 1.5 to 10 away, about half.
        let (mut joint, mut separate) = (0.0, 0.0);
        for k in 0..100 {
            let h = 0.1 + 0.009 * k as f64;
            let rho = (1.5f64 + 0.085 * k as f64).hypot(h);
            let (r0, r1) = (rho - 0.18, rho + 0.18);
            joint += remainder_2(r0, r1, 0.0, 0.18, h, (1.0, 0.0, 1.0));
            separate += remainder_separate(r0, r1, 0.0, 0.18, h, (1.0, 0.0, 1.0));
        }
        println!("joint / separate on a floor: {}", joint / separate);
        assert!(joint < 0.7 * separate, "{joint} against {separate}");
        // On the same floor (half size 0.18, a light 0.5 above it) the third order's bound is
        // about a third of the second's at 1.5, a sixth at 3 and a 26th at 10: it falls like
        // dm / rho, one order more.
        for (rho, most) in [(1.5f64, 0.5), (3.0, 0.25), (10.0, 0.06)] {
            let (r0, r1) = (rho - 0.18, rho + 0.18);
            let ratio = remainder(r0, r1, 0.0, 0.18, 0.5, (1.0, 0.0, 1.0))
                / remainder_2(r0, r1, 0.0, 0.18, 0.5, (1.0, 0.0, 1.0));
            println!("third / second order at {rho}: {ratio}");
            assert!(ratio < most, "at {rho}: {ratio}");
        }
    }

    /// Random groups of lights (boxes up to `spread` wide, 1 to 40 lights) in front of random
    /// patches: the largest ratio of the measured error of [`group_terms`] (against the exact
    /// sum, f64) to `scale` times [`group_remainder`], over `cases`.
    fn worst_group_ratio(scale: f64, cases: usize) -> f64 {
        worst_group_ratio_of(2, scale, cases)
    }

    /// [`worst_group_ratio`] for the group expansion to `order` 2 ([`group_terms`]) or 3
    /// ([`group_terms_3`], its bound [`group_remainder_3`]).
    fn worst_group_ratio_of(order: u32, scale: f64, cases: usize) -> f64 {
        let mut rng = SeededRng::new(11);
        let mut worst = 0.0f64;
        for k in 0..cases {
            let o = rng.in_box(DVec3::splat(-3.0), DVec3::splat(3.0));
            let m = unit(&mut rng);
            let side = 0.02 + 0.4 * rng.unit();
            let kappa = if k % 2 == 0 { 0.0 } else { 2.0 * rng.unit() };
            let Patch {
                pixels,
                lo,
                hi,
                c,
                nd,
                dm,
                ..
            } = patch(&mut rng, o, m, side, side, kappa);
            let att = ATTENUATIONS[k % 4];
            // a group: a box of side up to 1.5 at 1 to 12 of its sizes in front of the patch
            let spread = 0.05 + 1.5 * rng.unit();
            let dir = (m + 0.8 * unit(&mut rng)).normalize();
            let centre = o + dir * (spread * (1.0 + 11.0 * rng.unit()) + side);
            // few lights most often (one or two heavy ones off the centre err coherently)
            let count = 1 + (rng.unit().powi(3) * 40.0) as usize;
            let lights: Vec<(DVec3, f64)> = (0..count)
                .map(|_| {
                    let y = centre + rng.in_box(DVec3::splat(-0.5), DVec3::splat(0.5)) * spread;
                    (y, 0.1 + rng.unit())
                })
                .collect();
            if lights
                .iter()
                .any(|(y, _)| pixels.iter().any(|q| q.1.dot(*y - q.0) <= 0.0))
            {
                continue;
            }
            let (glo, ghi) = lights
                .iter()
                .fold((DVec3::splat(f64::MAX), DVec3::splat(f64::MIN)), |a, l| {
                    (a.0.min(l.0), a.1.max(l.0))
                });
            let wsum: f64 = lights.iter().map(|l| l.1).sum();
            let y0 = lights.iter().map(|l| l.0 * l.1).sum::<DVec3>() / wsum;
            let gap = (lo - ghi).max(glo - hi).max(DVec3::ZERO);
            let rho0 = gap.length();
            let rho1 = (ghi - lo).abs().max((glo - hi).abs()).length();
            if rho0 <= 0.0 {
                continue;
            }
            // the exact maxima over the pixels' normals and the lights (the GPU bounds them
            // by interval products, which are larger)
            let ns = lights
                .iter()
                .flat_map(|l| pixels.iter().map(move |q| q.1.dot(l.0 - y0).abs()))
                .fold(0.0, f64::max);
            let nr = lights
                .iter()
                .flat_map(|l| pixels.iter().map(move |q| q.1.dot(l.0 - c).abs()))
                .fold(0.0, f64::max)
                + nd;
            let (bound, t) = if order == 3 {
                let mo = Moments3::of(y0, lights.iter().copied());
                (
                    scale * group_remainder_3(rho0, rho1, ns + nd, dm, nr, &mo, att),
                    group_terms_3(y0 - c, &mo, att.0, att.1, att.2),
                )
            } else {
                let mo = Moments::of(y0, lights.iter().copied());
                (
                    scale * group_remainder(rho0, rho1, ns + nd, dm, nr, &mo, att),
                    group_terms(y0 - c, &mo, att.0, att.1, att.2),
                )
            };
            for (p, n) in &pixels {
                let exact: f64 = lights
                    .iter()
                    .map(|(y, w)| w * exact(*y, *p, *n, att.0, att.1, att.2))
                    .sum();
                let e = (exact - evaluate(&t, *p - c, *n)).abs();
                worst = worst.max(e / bound);
            }
        }
        worst
    }

    #[test]
    fn a_group_is_its_lights_to_second_order() {
        // one light: the group's terms are the light's
        let (y, c) = (DVec3::new(2.0, 1.5, -1.0), DVec3::ZERO);
        let one = Moments::of(y, [(y, 0.7)]);
        let (g, t) = (
            group_terms(y - c, &one, 1.0, 0.0, 1.0),
            terms(y - c, 1.0, 0.0, 1.0),
        );
        for k in 0..TERMS_2 {
            assert!(
                (g[k] - 0.7 * t[k]).abs() <= 1e-15 * t[k].abs().max(1.0),
                "term {k}"
            );
        }
        // (to second order only: its remainder bounds the rest)
        assert!(g[TERMS_2..].iter().all(|k| *k == 0.0));
        // a pair: at the centre, the error of the group's value falls like spread^3 (the
        // first and second moments are kept, so the leading error is third order)
        let n = DVec3::Y;
        let err = |s: f64| {
            let lights = [
                (y + DVec3::new(s, 0.3 * s, 0.0), 1.0),
                (y - DVec3::new(s, 0.0, 0.5 * s), 2.0),
            ];
            let centre = y;
            let m = Moments::of(centre, lights);
            let t = group_terms(centre - c, &m, 1.0, 0.0, 1.0);
            let exact: f64 = lights
                .iter()
                .map(|(l, w)| w * exact(*l, c, n, 1.0, 0.0, 1.0))
                .sum();
            (evaluate(&t, DVec3::ZERO, n) - exact).abs()
        };
        let order = (err(0.2) / err(0.1)).log2();
        assert!((2.7..3.3).contains(&order), "error order {order}");
    }

    #[test]
    fn the_group_remainder_bound_holds_and_an_eighth_of_it_does_not() {
        let r = worst_group_ratio(1.0, 4000);
        println!("worst measured group error / bound: {r}");
        assert!(r <= 1.0, "measured error {r} x its bound");
        let eighth = worst_group_ratio(0.125, 4000);
        assert!(
            eighth > 1.0,
            "an eighth of the bound still holds ({eighth})"
        );
    }

    #[test]
    fn the_third_order_group_remainder_bound_holds_and_an_eighth_of_it_does_not() {
        let r = worst_group_ratio_of(3, 1.0, 4000);
        println!("worst measured group error / bound, third order: {r}");
        assert!(r <= 1.0, "measured error {r} x its bound");
        let eighth = worst_group_ratio_of(3, 0.125, 4000);
        assert!(eighth > 1.0, "an eighth of the bound still holds ({eighth})");
    }

    #[test]
    fn a_group_to_third_order_is_its_lights_to_fourth() {
        // a pair: at the centre the error of the third-order group falls like spread^4 (its
        // third moments are kept), where the second order's falls like spread^3
        let (y, c, n) = (DVec3::new(2.0, 1.5, -1.0), DVec3::ZERO, DVec3::Y);
        let err = |s: f64, order: u32| {
            let lights = [
                (y + DVec3::new(s, 0.3 * s, 0.0), 1.0),
                (y - DVec3::new(0.4 * s, 0.0, 0.5 * s), 2.0),
                (y + DVec3::new(0.0, -0.7 * s, 0.2 * s), 0.5),
            ];
            let wsum: f64 = lights.iter().map(|l| l.1).sum();
            let centre = lights.iter().map(|l| l.0 * l.1).sum::<DVec3>() / wsum;
            let t = if order == 3 {
                group_terms_3(centre - c, &Moments3::of(centre, lights), 1.0, 0.0, 1.0)
            } else {
                group_terms(centre - c, &Moments::of(centre, lights), 1.0, 0.0, 1.0)
            };
            let exact: f64 = lights
                .iter()
                .map(|(l, w)| w * exact(*l, c, n, 1.0, 0.0, 1.0))
                .sum();
            (evaluate(&t, DVec3::ZERO, n) - exact).abs()
        };
        let (o2, o3) = (
            (err(0.2, 2) / err(0.1, 2)).log2(),
            (err(0.2, 3) / err(0.1, 3)).log2(),
        );
        assert!((2.7..3.3).contains(&o2), "second order's error order {o2}");
        assert!((3.7..4.3).contains(&o3), "third order's error order {o3}");
    }

    /// What the third order would buy the light cut: a leaf of the bench family (32 lights in
    /// a 1.1 x 0.9 x 1.1 box, 0.1-1 above a floor) against an 8x8 tile of its floor 0.5 wide,
    /// at horizontal distances rho: the third-order group bound against the second's.
    /// Measured: 0.49 of it at 6 units, 0.16 at 12, 0.06 at 24 (and 2x at 3, where neither
    /// bound is below the leaf's own contribution: a node would take the lesser).
    #[test]
    fn the_third_order_group_bound_is_tighter_for_the_bench_leaves_beyond_a_few_units() {
        let mut rng = SeededRng::new(3);
        let att = (1.0, 0.0, 1.0);
        let (dm, nd) = (0.25 * 2f64.sqrt(), 0.0); // a flat tile through its centre, half 0.25
        for (rho, most) in [(6.0, 0.6), (12.0, 0.25), (24.0, 0.1)] {
            let centre = DVec3::new(rho, 0.55, 0.0);
            let lights: Vec<(DVec3, f64)> = (0..32)
                .map(|_| {
                    let o = rng.in_box(DVec3::new(-0.55, -0.45, -0.55), DVec3::new(0.55, 0.45, 0.55));
                    (centre + o, 0.02 + 0.06 * rng.unit())
                })
                .collect();
            let wsum: f64 = lights.iter().map(|l| l.1).sum();
            let y0 = lights.iter().map(|l| l.0 * l.1).sum::<DVec3>() / wsum;
            let (lo, hi) = (centre - DVec3::new(0.55, 0.45, 0.55), centre + DVec3::new(0.55, 0.45, 0.55));
            let (tlo, thi) = (DVec3::new(-0.25, 0.0, -0.25), DVec3::new(0.25, 0.0, 0.25));
            let rho0 = (tlo - hi).max(lo - thi).max(DVec3::ZERO).length();
            let rho1 = (hi - tlo).abs().max((lo - thi).abs()).length();
            // floor normals: |n . s| <= 0.45 + the centroid's offset, |n . r| <= 1
            let ns = 0.45 + (y0.y - centre.y).abs();
            let nr = hi.y + nd;
            let two = group_remainder(rho0, rho1, ns + nd, dm, nr, &Moments::of(y0, lights.iter().copied()), att);
            let three = group_remainder_3(rho0, rho1, ns + nd, dm, nr, &Moments3::of(y0, lights.iter().copied()), att);
            println!("rho {rho}: second-order bound {two:.3e}, third {three:.3e}, ratio {:.3}", three / two);
            assert!(three < most * two, "at {rho}: {three} against {two}");
        }
    }

    /// The termwise factors at rho0 bound B and C at every rho >= rho0 and sigma in [-1, 1]
    /// (each term falls with rho there; sampled out to 30 rho0), for the whole family, and
    /// beat the mixed factors where the range is wide.
    #[test]
    fn the_termwise_quartic_factors_bound_the_whole_range() {
        let mut tighter = 0;
        for att in ATTENUATIONS {
            for rho0 in [0.3, 0.7, 1.0, 2.0, 5.0, 20.0] {
                let Some((tb, tc)) = quartic_factors_termwise(rho0, att) else {
                    continue;
                };
                for i in 0..=200 {
                    let rho = rho0 * (1.0 + 29.0 * (i as f64 / 200.0).powi(2));
                    let (g2, g3, g4) = kernel_magnitudes_4(rho, att.0, att.1, att.2);
                    let r2 = rho * rho;
                    for j in 0..=20 {
                        let sigma = -1.0 + j as f64 / 10.0;
                        let s2 = sigma * sigma;
                        // (signs: g2 > 0 > g3, g4 > 0)
                        let b = 3.0 * g2 - 6.0 * g3 * r2 * s2 + g4 * r2 * r2 * s2 * s2;
                        let c = sigma * (12.0 * g2 - 4.0 * g3 * r2 * s2);
                        assert!(b.abs() <= tb * (1.0 + 1e-12), "{att:?} {rho0} {rho}: B");
                        assert!(c.abs() <= tc * (1.0 + 1e-12), "{att:?} {rho0} {rho}: C");
                    }
                }
                let rho1 = 1.5 * rho0;
                let near = kernel_magnitudes_4(rho0, att.0, att.1, att.2);
                let far = kernel_magnitudes_4(rho1, att.0, att.1, att.2);
                let (mb, _) = quartic_factors(near, far, rho0, rho1);
                tighter += (tb < mb) as u32;
            }
        }
        assert!(tighter >= 12, "the termwise B was the tighter {tighter} times");
    }

    #[test]
    fn kernel_derivatives_match_finite_differences() {
        for (a, b, c) in [(1.0, 0.0, 1.0), (0.0, 1.0, 1.0), (0.3, 0.7, 0.2)] {
            for rho in [0.5, 1.0, 3.0, 10.0] {
                let eps = 1e-5 * rho;
                let h = |r: f64| kernel(r, a, b, c).0;
                let g1 = |r: f64| kernel(r, a, b, c).1;
                let (_, g1v, g2v) = kernel(rho, a, b, c);
                let fd1 = (h(rho + eps) - h(rho - eps)) / (2.0 * eps) / rho;
                let fd2 = (g1(rho + eps) - g1(rho - eps)) / (2.0 * eps) / rho;
                assert!(
                    (fd1 - g1v).abs() <= 1e-6 * g1v.abs(),
                    "g1 {a} {b} {c} {rho}"
                );
                assert!(
                    (fd2 - g2v).abs() <= 1e-5 * g2v.abs(),
                    "g2 {a} {b} {c} {rho}"
                );
                let g2 = |r: f64| kernel(r, a, b, c).2;
                let fd3 = ((g2(rho + eps) - g2(rho - eps)) / (2.0 * eps)).abs();
                let (_, _, g3) = kernel_magnitudes(rho, a, b, c);
                assert!((fd3 - g3).abs() <= 1e-5 * g3, "g2' {a} {b} {c} {rho}");
                // the third-order kernel: g3 = g2' / rho, |g4| = |g3'| / rho
                let k3 = kernel_g3(rho, a, b, c);
                let fd_g3 = (g2(rho + eps) - g2(rho - eps)) / (2.0 * eps) / rho;
                assert!((fd_g3 - k3).abs() <= 1e-5 * k3.abs(), "g3 {a} {b} {c} {rho}");
                let g3f = |r: f64| kernel_g3(r, a, b, c);
                let fd_g4 = ((g3f(rho + eps) - g3f(rho - eps)) / (2.0 * eps) / rho).abs();
                let (m2, m3, m4) = kernel_magnitudes_4(rho, a, b, c);
                assert!((m2 - g2v.abs()).abs() <= 1e-12 * m2, "|g2| {a} {b} {c} {rho}");
                assert!((m3 - k3.abs()).abs() <= 1e-12 * m3, "|g3| {a} {b} {c} {rho}");
                assert!((fd_g4 - m4).abs() <= 1e-4 * m4, "|g4| {a} {b} {c} {rho}");
            }
        }
    }
}

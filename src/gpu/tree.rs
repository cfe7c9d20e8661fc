//! The light hierarchy the culling pass walks (cull.comp, `walk_tree`; docs/many-lights.md,
//! "Light hierarchy"): built on the host, in f64, over the spatially ordered light buffer.
//!
//! Leaves are the light buffer's runs of [`RUN`] lights (leaf `k` holds lights `32k ..`, so a
//! leaf's index is its run's); each level above groups [`BRANCH`] consecutive nodes of the one
//! below, until a level has at most [`BRANCH`] nodes: the roots. Nodes are stored bottom-up
//! (leaves first, roots last), each with the [`GpuRun`] bound of its lights (a box, the
//! smallest attenuation, summed intensities and the spot cone: `run_bound` culls a node
//! exactly as it culls a run) and, for a node the far field may take, the moments of its
//! lights' diffuse intensities about their centroid to third order (`far_field::Moments3`,
//! per channel), from which cull.comp adds the node to a tile's expansion in O(1)
//! (`eq:far-group`, `eq:far-group-3`).

use glam::{DMat3, DVec3};

use crate::far_field::Moments3;
use crate::gpu::layout::{f32_up as up, GpuLight, GpuNode, GpuRun, LIGHT_POINT, RUN, WALK_END};

/// Children per inner node.
pub const BRANCH: usize = 8;

/// The hierarchy as uploaded: nodes bottom-up, and where the roots are.
#[derive(Clone, Debug, Default)]
pub struct GpuLightTree {
    pub nodes: Vec<GpuNode>,
    /// Index of the first root and the number of roots.
    pub roots: (u32, u32),
    /// Levels, leaves included.
    #[cfg_attr(not(feature = "lab"), allow(dead_code))] // read by the lab
    pub levels: u32,
}

fn position(l: &GpuLight) -> DVec3 {
    let p = l.position_type;
    DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// Whether `l` may join a far field: a point light without a range, with a finite position.
fn far_kind(l: &GpuLight) -> bool {
    l.position_type[3] as u32 == LIGHT_POINT
        && l.c_pad[1] == 0.0
        && l.position_type[..3].iter().all(|x| x.is_finite())
}

/// The node of `lights` (consecutive in the light buffer, from `first`), with `children` and
/// `run`, the bound of those lights (a leaf's run, or its children's merged).
fn node(
    lights: &[GpuLight],
    first: usize,
    children: (u32, u32),
    run: GpuRun,
    frame: DMat3,
) -> GpuNode {
    let att = lights
        .first()
        .map_or([0.0; 3], |l| [l.diffuse_a[3], l.specular_b[3], l.c_pad[0]]);
    let same_att = lights
        .iter()
        .all(|l| [l.diffuse_a[3], l.specular_b[3], l.c_pad[0]] == att);
    let mut far = !lights.is_empty() && same_att && lights.iter().all(far_kind);
    // The centre: the centroid weighted by the summed diffuse channels (the box's centre if
    // they are all 0).
    let weight = |l: &GpuLight| (0..3).map(|k| l.diffuse_a[k] as f64).sum::<f64>();
    let total: f64 = lights.iter().map(weight).sum();
    let centre = if total > 0.0 {
        lights
            .iter()
            .map(|l| position(l) * weight(l))
            .sum::<DVec3>()
            / total
    } else {
        let (b0, b1) = (run.box_min, run.box_max_la);
        DVec3::new(
            0.5 * (b0[0] as f64 + b1[0] as f64),
            0.5 * (b0[1] as f64 + b1[1] as f64),
            0.5 * (b0[2] as f64 + b1[2] as f64),
        )
    };
    let mut n = GpuNode {
        run,
        centre_flags: [centre.x as f32, centre.y as f32, centre.z as f32, 0.0],
        att: [att[0], att[1], att[2], 0.0],
        links: [children.0, children.1, first as u32, lights.len() as u32],
        ..bytemuck::Zeroable::zeroed()
    };
    // Moments about the centre as the GPU holds it (f32), so that no offset is lost.
    let c32 = DVec3::new(
        n.centre_flags[0] as f64,
        n.centre_flags[1] as f64,
        n.centre_flags[2] as f64,
    );
    for ch in 0..3 {
        let m3 = Moments3::of(
            c32,
            lights.iter().map(|l| (position(l), l.diffuse_a[ch] as f64)),
        );
        let m = m3.m;
        n.s1[ch] = [m.s1.x as f32, m.s1.y as f32, m.s1.z as f32, 0.0];
        n.m2[2 * ch] = [
            m.m2[0] as f32,
            m.m2[1] as f32,
            m.m2[2] as f32,
            m.m2[3] as f32,
        ];
        n.m2[2 * ch + 1] = [m.m2[4] as f32, m.m2[5] as f32, 0.0, 0.0];
        n.abs[ch] = [up(m.abs[0]), up(m.abs[1]), up(m.abs[2]), up(m.w)];
        let t = &m3.m3;
        n.m3[3 * ch] = [t[0] as f32, t[1] as f32, t[2] as f32, t[3] as f32];
        n.m3[3 * ch + 1] = [t[4] as f32, t[5] as f32, t[6] as f32, t[7] as f32];
        n.m3[3 * ch + 2] = [t[8] as f32, t[9] as f32, up(m3.abs4), 0.0];
        let finite = n.abs[ch].iter().chain(&n.s1[ch]).all(|x| x.is_finite())
            && n.m2[2 * ch..2 * ch + 2].iter().flatten().all(|x| x.is_finite())
            && n.m3[3 * ch..3 * ch + 3].iter().flatten().all(|x| x.is_finite());
        far &= finite;
    }
    n.centre_flags[3] = far as u32 as f32;
    let points: Vec<DVec3> = lights.iter().map(position).collect();
    n.obb = oriented_box(&points, frame);
    n
}

/// The box of `points` along `frame`'s axes ([`GpuNode::obb`]; the scene's world axes as the
/// view sees them): a slab of lights over a floor, seen at an angle, has a view-space box that
/// reaches through the floor, its box in the frame the scene was laid out in does not (scenes
/// are built of floors and walls along their axes; a surface along no axis gains nothing, and
/// loses nothing: the GPU takes the tighter of both boxes). The axes are stored in f32 and the
/// extents computed against the stored axes and centre (in f64, rounded up), so that every
/// light lies in the box the GPU reads.
fn oriented_box(points: &[DVec3], frame: DMat3) -> [[f32; 4]; 4] {
    let mean = points.iter().sum::<DVec3>() / points.len().max(1) as f64;
    let f32_of = |v: DVec3| DVec3::new(v.x as f32 as f64, v.y as f32 as f64, v.z as f32 as f64);
    let axes = DMat3::from_cols(
        f32_of(frame.x_axis),
        f32_of(frame.y_axis),
        f32_of(frame.z_axis),
    );
    let inverse = axes.inverse();
    let extent = |o: DVec3| {
        points.iter().fold((DVec3::MAX, DVec3::MIN), |(lo, hi), p| {
            let t = inverse * (*p - o);
            (lo.min(t), hi.max(t))
        })
    };
    let (lo, hi) = extent(mean);
    let o = f32_of(mean + axes * (0.5 * (lo + hi)));
    let (lo, hi) = extent(o);
    let h = lo.abs().max(hi.abs()) * (1.0 + 1e-9);
    let mut obb = [[0.0f32; 4]; 4];
    for (k, a) in [axes.x_axis, axes.y_axis, axes.z_axis].into_iter().enumerate() {
        obb[k] = [a.x as f32, a.y as f32, a.z as f32, up(h[k])];
    }
    obb[3] = [o.x as f32, o.y as f32, o.z as f32, 0.0];
    if inverse.is_finite() && obb.iter().flatten().all(|x| x.is_finite()) {
        obb
    } else if frame != DMat3::IDENTITY {
        // a singular frame: the view's own axes (the axis-aligned box again)
        oriented_box(points, DMat3::IDENTITY)
    } else {
        // non-finite lights: no far node holds one (`far_kind`), so no test reads this
        [[0.0; 4]; 4]
    }
}

/// The bound of two runs' lights together (every field of [`GpuRun`] bounds every member).
fn merge(a: &GpuRun, b: &GpuRun) -> GpuRun {
    let min3 = |x: [f32; 4], y: [f32; 4]| [x[0].min(y[0]), x[1].min(y[1]), x[2].min(y[2])];
    let max3 = |x: [f32; 4], y: [f32; 4]| [x[0].max(y[0]), x[1].max(y[1]), x[2].max(y[2])];
    let sum3 = |x: [f32; 4], y: [f32; 4]| {
        [
            up(x[0] as f64 + y[0] as f64),
            up(x[1] as f64 + y[1] as f64),
            up(x[2] as f64 + y[2] as f64),
        ]
    };
    let lo = min3(a.box_min, b.box_min);
    let hi = max3(a.box_max_la, b.box_max_la);
    let att = min3(a.att_ld, b.att_ld);
    let (sa, sd, ss) = (
        sum3(a.sum_a_ls, b.sum_a_ls),
        sum3(a.sum_d_cos, b.sum_d_cos),
        sum3(a.sum_s, b.sum_s),
    );
    // The spot cone: merged only when both are spot runs (else no cone: pi, cos -1).
    let (axis, spread, cos) = {
        let (sa_, sb_) = (a.spot_axis_spread, b.spot_axis_spread);
        let pi = std::f32::consts::PI;
        if sa_[3] < pi && sb_[3] < pi {
            let va = DVec3::new(sa_[0] as f64, sa_[1] as f64, sa_[2] as f64);
            let vb = DVec3::new(sb_[0] as f64, sb_[1] as f64, sb_[2] as f64);
            match (va + vb).try_normalize() {
                Some(ax) => {
                    let s = (ax.dot(va).clamp(-1.0, 1.0).acos() + sa_[3] as f64)
                        .max(ax.dot(vb).clamp(-1.0, 1.0).acos() + sb_[3] as f64)
                        + 1e-6;
                    (ax, (s as f32).min(pi), a.sum_d_cos[3].min(b.sum_d_cos[3]))
                }
                None => (DVec3::ZERO, pi, -1.0),
            }
        } else {
            (DVec3::ZERO, pi, -1.0)
        }
    };
    let range = if a.range_pad[0] == 0.0 || b.range_pad[0] == 0.0 {
        0.0
    } else {
        a.range_pad[0].max(b.range_pad[0])
    };
    GpuRun {
        box_min: [lo[0], lo[1], lo[2], a.box_min[3].max(b.box_min[3])],
        box_max_la: [hi[0], hi[1], hi[2], a.box_max_la[3].max(b.box_max_la[3])],
        att_ld: [att[0], att[1], att[2], a.att_ld[3].max(b.att_ld[3])],
        sum_a_ls: [sa[0], sa[1], sa[2], a.sum_a_ls[3].max(b.sum_a_ls[3])],
        sum_d_cos: [sd[0], sd[1], sd[2], cos],
        sum_s: [ss[0], ss[1], ss[2], 0.0],
        spot_axis_spread: [axis.x as f32, axis.y as f32, axis.z as f32, spread],
        range_pad: [range, 0.0, 0.0, 0.0],
    }
}

/// The nodes [`build`] makes for `lights` lights (for the device-limit check before it runs).
pub fn node_count(lights: usize) -> u64 {
    if lights == 0 {
        return 0;
    }
    let mut count = lights.div_ceil(RUN);
    let mut total = count;
    while count > BRANCH {
        count = count.div_ceil(BRANCH);
        total += count;
    }
    total as u64
}

/// Each node's [`GpuNode::walk`]: the node after it and its subtree in a depth-first walk of
/// `roots` (first, count), children in index order. Parents come after their children in
/// `nodes`, so going from the last node down visits every parent before its children.
fn link_walk(nodes: &mut [GpuNode], roots: (usize, usize)) {
    let (r0, rn) = roots;
    for (k, root) in nodes[r0..r0 + rn].iter_mut().enumerate() {
        root.walk[0] = if k + 1 < rn { (r0 + k + 1) as u32 } else { WALK_END };
    }
    for i in (0..nodes.len()).rev() {
        let [c0, cn, ..] = nodes[i].links;
        let after = nodes[i].walk[0];
        for c in c0..c0 + cn {
            nodes[c as usize].walk[0] = if c + 1 < c0 + cn { c + 1 } else { after };
        }
    }
}

/// The hierarchy over `lights` (in the light buffer's order); `frame`: the scene's world axes
/// in the lights' (view) space, the columns of the view's rotation, along which each node
/// also bounds its lights ([`GpuNode::obb`]).
pub fn build(lights: &[GpuLight], frame: DMat3) -> GpuLightTree {
    if lights.is_empty() {
        return GpuLightTree::default();
    }
    let mut nodes: Vec<GpuNode> = lights
        .chunks(RUN)
        .enumerate()
        .zip(GpuRun::of(lights))
        .map(|((k, c), run)| node(c, k * RUN, (0, 0), run, frame))
        .collect();
    // (first node, count) of the level below
    let (mut below, mut count) = (0usize, nodes.len());
    let mut levels = 1;
    while count > BRANCH {
        let start = nodes.len();
        for g in 0..count.div_ceil(BRANCH) {
            let c0 = below + g * BRANCH;
            let c1 = (c0 + BRANCH).min(below + count);
            let first = nodes[c0].links[2] as usize;
            let last = (nodes[c1 - 1].links[2] + nodes[c1 - 1].links[3]) as usize;
            // the children's bounds merged (not the lights' again)
            let run = nodes[c0 + 1..c1]
                .iter()
                .fold(nodes[c0].run, |a, n| merge(&a, &n.run));
            nodes.push(node(
                &lights[first..last],
                first,
                (c0 as u32, (c1 - c0) as u32),
                run,
                frame,
            ));
        }
        below = start;
        count = nodes.len() - start;
        levels += 1;
    }
    link_walk(&mut nodes, (below, count));
    GpuLightTree {
        nodes,
        roots: (below as u32, count as u32),
        levels,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::gpu::layout::LIGHT_SPOT;

    fn light(p: [f32; 3], d: f32) -> GpuLight {
        GpuLight {
            position_type: [p[0], p[1], p[2], LIGHT_POINT as f32],
            diffuse_a: [d, 0.5 * d, 0.25 * d, 1.0],
            specular_b: [0.1, 0.1, 0.1, 0.0],
            c_pad: [1.0, 0.0, 0.0, 0.0],
            ..bytemuck::Zeroable::zeroed()
        }
    }

    /// The stackless walk (pixel_cut.glsl) from the first root: opening every node visits
    /// each node once, parents before children, every leaf's lights in buffer order; opening
    /// none visits the roots alone.
    #[test]
    fn the_walk_links_visit_every_node_once_depth_first() {
        for count in [1usize, 31, 33, 256, 257, 5000, 40_000] {
            let lights: Vec<GpuLight> = (0..count)
                .map(|i| light([i as f32 * 0.01, 0.5, (i % 7) as f32], 0.05))
                .collect();
            let tree = build(&lights, DMat3::IDENTITY);
            let walk = |open: bool| {
                let mut seen = Vec::new();
                let mut i = tree.roots.0;
                while i != WALK_END {
                    seen.push(i);
                    assert!(seen.len() <= tree.nodes.len(), "{count}: the walk loops");
                    let n = &tree.nodes[i as usize];
                    i = if open && n.links[1] > 0 { n.links[0] } else { n.walk[0] };
                }
                seen
            };
            let all = walk(true);
            let mut sorted = all.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), tree.nodes.len(), "{count}: every node once");
            assert_eq!(all.len(), tree.nodes.len(), "{count}: every node once");
            let leaves: Vec<u32> = all
                .iter()
                .map(|&i| tree.nodes[i as usize].links)
                .filter(|l| l[1] == 0)
                .map(|l| l[2])
                .collect();
            assert!(leaves.windows(2).all(|w| w[0] + RUN as u32 == w[1]), "{count}");
            let (r0, rn) = tree.roots;
            assert_eq!(walk(false), (r0..r0 + rn).collect::<Vec<u32>>(), "{count}");
        }
    }

    #[test]
    fn nodes_cover_their_children_and_the_roots_cover_all() {
        let lights: Vec<GpuLight> = (0..5000)
            .map(|i| {
                let t = i as f32 * 0.37;
                light([t.sin() * 9.0, (t * 0.7).cos(), t.cos() * 9.0], 0.05)
            })
            .collect();
        let tree = build(&lights, DMat3::IDENTITY);
        assert_eq!(tree.nodes.len() as u64, node_count(lights.len()));
        let (r0, rn) = tree.roots;
        assert!(rn as usize <= BRANCH);
        let covered: u32 = (r0..r0 + rn).map(|r| tree.nodes[r as usize].links[3]).sum();
        assert_eq!(covered as usize, lights.len());
        for n in &tree.nodes {
            let (c0, cn) = (n.links[0] as usize, n.links[1] as usize);
            if cn == 0 {
                assert!(n.links[3] as usize <= RUN && (n.links[2] as usize).is_multiple_of(RUN));
                continue;
            }
            let lights_below: u32 = (c0..c0 + cn).map(|c| tree.nodes[c].links[3]).sum();
            assert_eq!(lights_below, n.links[3]);
            for c in &tree.nodes[c0..c0 + cn] {
                for a in 0..3 {
                    assert!(n.run.box_min[a] <= c.run.box_min[a]);
                    assert!(n.run.box_max_la[a] >= c.run.box_max_la[a]);
                    assert!(n.run.sum_d_cos[a] >= c.run.sum_d_cos[a]);
                }
            }
            // weight and the first moment about the centroid (~0 for the weighting channel
            // sum; per channel the intensities are proportional here)
            assert!(n.centre_flags[3] == 1.0);
            let w = n.abs[0][3] as f64;
            let expect: f64 = lights[n.links[2] as usize..][..n.links[3] as usize]
                .iter()
                .map(|l| l.diffuse_a[0] as f64)
                .sum();
            assert!(w >= expect && w - expect <= 1e-6 * expect);
            let s1 = n.s1[0];
            assert!(((s1[0].abs() + s1[1].abs() + s1[2].abs()) as f64) <= 1e-3 * w);
        }
    }

    /// A slab of lights 0.1 to 0.3 over a floor, in the view space of a camera tilted 30
    /// degrees: every light lies in its node's box along the world axes (the GPU's reading:
    /// the stored f32 axes, centre and extents), whose extent along the floor's normal is the
    /// slab's, while the view-space box reaches below the floor.
    #[test]
    fn a_nodes_world_axis_box_holds_its_lights_and_is_thin_where_they_are() {
        let view = DMat3::from_rotation_x(30f64.to_radians());
        let lights: Vec<GpuLight> = (0..256)
            .map(|i| {
                let t = i as f64 * 0.618;
                let world = DVec3::new((t * 7.1).sin() * 2.0, 0.2 + 0.1 * (t * 3.3).cos(), t.cos());
                let v = view * world;
                light([v.x as f32, v.y as f32, v.z as f32], 0.05)
            })
            .collect();
        let tree = build(&lights, view);
        let up = view * DVec3::Y;
        for n in &tree.nodes {
            let axes: Vec<DVec3> = (0..3)
                .map(|k| DVec3::new(n.obb[k][0] as f64, n.obb[k][1] as f64, n.obb[k][2] as f64))
                .collect();
            let o = DVec3::new(n.obb[3][0] as f64, n.obb[3][1] as f64, n.obb[3][2] as f64);
            let inverse = DMat3::from_cols(axes[0], axes[1], axes[2]).inverse();
            let (first, count) = (n.links[2] as usize, n.links[3] as usize);
            for l in &lights[first..first + count] {
                let t = inverse * (position(l) - o);
                for k in 0..3 {
                    assert!(t[k].abs() <= n.obb[k][3] as f64, "{k}: {t:?} {:?}", n.obb);
                }
            }
            // along the floor's normal (the world's y): at most the slab's half thickness
            // (0.1, and a little for f32); the lowest light of the box is over the floor
            assert!(n.obb[1][3] <= 0.1 + 1e-5, "{:?}", n.obb);
            let lowest = up.dot(o) - n.obb[1][3] as f64 * up.dot(axes[1]).abs();
            assert!(lowest > 0.09, "{lowest}");
        }
        // the view-space box of the root level reaches below the floor
        let r = &tree.nodes[tree.roots.0 as usize].run;
        let lowest_corner = (0..8)
            .map(|i| {
                let pick = |k: usize| {
                    let (lo, hi) = (r.box_min[k] as f64, r.box_max_la[k] as f64);
                    if i >> k & 1 == 0 { lo } else { hi }
                };
                up.dot(DVec3::new(pick(0), pick(1), pick(2)))
            })
            .fold(f64::MAX, f64::min);
        assert!(lowest_corner < 0.0, "{lowest_corner}");
    }

    #[test]
    fn mixed_nodes_are_not_far_candidates() {
        let mut lights: Vec<GpuLight> = (0..64).map(|i| light([i as f32, 0.0, 0.0], 0.1)).collect();
        lights[3].position_type[3] = LIGHT_SPOT as f32;
        lights[40].c_pad[1] = 2.0; // a range
        let tree = build(&lights, DMat3::IDENTITY);
        assert_eq!(tree.nodes[0].centre_flags[3], 0.0);
        assert_eq!(tree.nodes[1].centre_flags[3], 0.0);
        let mut l2 = lights.clone();
        l2[3] = light([3.0, 0.0, 0.0], 0.1);
        l2[40] = light([40.0, 0.0, 0.0], 0.1);
        l2[50].c_pad[0] = 2.0; // another attenuation
        let t2 = build(&l2, DMat3::IDENTITY);
        assert_eq!(t2.nodes[0].centre_flags[3], 1.0);
        assert_eq!(t2.nodes[1].centre_flags[3], 0.0);
    }
}

//! The light hierarchy the culling pass walks (cull.comp, `walk_tree`; docs/many-lights.md,
//! "Light hierarchy"): built on the host, in f64, over the spatially ordered light buffer.
//!
//! Leaves are the light buffer's runs of [`RUN`] lights (leaf `k` holds lights `32k ..`, so a
//! leaf's index is its run's); each level above groups [`BRANCH`] consecutive nodes of the one
//! below, until a level has at most [`BRANCH`] nodes: the roots. Nodes are stored bottom-up
//! (leaves first, roots last), each with the [`GpuRun`] bound of its lights (a box, the
//! smallest attenuation, summed intensities and the spot cone: `run_bound` culls a node
//! exactly as it culls a run) and, for a node the far field may take, the moments of its
//! lights' diffuse intensities about their centroid (`far_field::Moments`, per channel), from
//! which cull.comp adds the node to a tile's expansion in O(1) (`eq:far-group`).

use glam::DVec3;

use crate::far_field::Moments;
use crate::gpu::layout::{f32_up as up, GpuLight, GpuNode, GpuRun, LIGHT_POINT, RUN};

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
fn node(lights: &[GpuLight], first: usize, children: (u32, u32), run: GpuRun) -> GpuNode {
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
        let m = Moments::of(
            c32,
            lights.iter().map(|l| (position(l), l.diffuse_a[ch] as f64)),
        );
        n.s1[ch] = [m.s1.x as f32, m.s1.y as f32, m.s1.z as f32, 0.0];
        n.m2[2 * ch] = [
            m.m2[0] as f32,
            m.m2[1] as f32,
            m.m2[2] as f32,
            m.m2[3] as f32,
        ];
        n.m2[2 * ch + 1] = [m.m2[4] as f32, m.m2[5] as f32, 0.0, 0.0];
        n.abs[ch] = [up(m.abs[0]), up(m.abs[1]), up(m.abs[2]), up(m.w)];
        let finite = n.abs[ch].iter().chain(&n.s1[ch]).all(|x| x.is_finite())
            && n.m2[2 * ch].iter().all(|x| x.is_finite());
        far &= finite;
    }
    n.centre_flags[3] = far as u32 as f32;
    n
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

/// The hierarchy over `lights` (in the light buffer's order).
pub fn build(lights: &[GpuLight]) -> GpuLightTree {
    if lights.is_empty() {
        return GpuLightTree::default();
    }
    let mut nodes: Vec<GpuNode> = lights
        .chunks(RUN)
        .enumerate()
        .zip(GpuRun::of(lights))
        .map(|((k, c), run)| node(c, k * RUN, (0, 0), run))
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
            ));
        }
        below = start;
        count = nodes.len() - start;
        levels += 1;
    }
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

    #[test]
    fn nodes_cover_their_children_and_the_roots_cover_all() {
        let lights: Vec<GpuLight> = (0..5000)
            .map(|i| {
                let t = i as f32 * 0.37;
                light([t.sin() * 9.0, (t * 0.7).cos(), t.cos() * 9.0], 0.05)
            })
            .collect();
        let tree = build(&lights);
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

    #[test]
    fn mixed_nodes_are_not_far_candidates() {
        let mut lights: Vec<GpuLight> = (0..64).map(|i| light([i as f32, 0.0, 0.0], 0.1)).collect();
        lights[3].position_type[3] = LIGHT_SPOT as f32;
        lights[40].c_pad[1] = 2.0; // a range
        let tree = build(&lights);
        assert_eq!(tree.nodes[0].centre_flags[3], 0.0);
        assert_eq!(tree.nodes[1].centre_flags[3], 0.0);
        let mut l2 = lights.clone();
        l2[3] = light([3.0, 0.0, 0.0], 0.1);
        l2[40] = light([40.0, 0.0, 0.0], 0.1);
        l2[50].c_pad[0] = 2.0; // another attenuation
        let t2 = build(&l2);
        assert_eq!(t2.nodes[0].centre_flags[3], 1.0);
        assert_eq!(t2.nodes[1].centre_flags[3], 0.0);
    }
}

//! Which octree nodes a frame wants, by screen-space error: a node's points stand for its
//! cube with a spacing of about side / √points; seen from distance d that spacing covers
//! `spacing / d · f` pixels (f the focal length in pixels). Starting at the root, the node
//! with the largest error is taken next while the points taken stay within the budget; a
//! node's children are candidates once it is taken and its error exceeds the target. Nodes
//! outside the view frustum are skipped with their subtrees.

use glam::{Mat4, Vec3, Vec4};
use pcresample_core::io::CopcNode;
use std::collections::{BinaryHeap, HashMap};

/// One node as the viewer sees it: its cube in the render frame and its points.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeNode {
    /// The node as the hierarchy lists it.
    pub node: CopcNode,
    /// Low corner of its cube (render frame).
    pub lo: Vec3,
    /// High corner.
    pub hi: Vec3,
    /// Its children's indices.
    pub children: Vec<usize>,
}

impl TreeNode {
    fn spacing(&self) -> f32 {
        (self.hi.x - self.lo.x) / (self.node.points.max(1) as f32).sqrt()
    }
}

/// The octree of a COPC file in the render frame (coordinates minus `origin`).
#[derive(Debug, Clone, PartialEq)]
pub struct Tree {
    /// Every node with points; `nodes[root]` is level 0.
    pub nodes: Vec<TreeNode>,
    /// The root's index, if the file has one.
    pub root: Option<usize>,
}

impl Tree {
    /// The tree of `nodes` in the cube `centre ± halfsize`, shifted by `-origin`. Nodes whose
    /// parent is missing are unreachable (as for any COPC reader) and left out.
    pub fn new(nodes: &[CopcNode], centre: [f64; 3], halfsize: f64, origin: [f64; 3]) -> Self {
        let key = |n: &CopcNode| (n.level, n.xyz);
        let at: HashMap<(i32, [i32; 3]), usize> = nodes.iter().enumerate().map(|(i, n)| (key(n), i)).collect();
        let mut out: Vec<TreeNode> = nodes
            .iter()
            .map(|n| {
                let side = 2.0 * halfsize / f64::from(1u32 << n.level.clamp(0, 30));
                let lo = [0, 1, 2].map(|a| centre[a] - halfsize + side * f64::from(n.xyz[a]) - origin[a]);
                #[allow(clippy::cast_possible_truncation, reason = "render-frame coordinates")]
                let v = |p: [f64; 3]| Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32);
                TreeNode {
                    node: *n,
                    lo: v(lo),
                    hi: v(lo.map(|c| c + side)),
                    children: Vec::new(),
                }
            })
            .collect();
        for (i, n) in nodes.iter().enumerate() {
            if n.level > 0 {
                let parent = (n.level - 1, n.xyz.map(|c| c >> 1));
                if let Some(&p) = at.get(&parent) {
                    out[p].children.push(i);
                }
            }
        }
        let root = nodes.iter().position(|n| n.level == 0);
        Self { nodes: out, root }
    }
}

/// What a frame sees from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eye {
    /// Projection times view (render frame to clip space).
    pub view_proj: Mat4,
    /// Camera position (render frame).
    pub position: Vec3,
    /// Focal length in pixels: viewport height / (2 tan(fov_y / 2)).
    pub focal_px: f32,
}

/// Whether the box `lo..hi` may be in view: not wholly outside one clip plane.
fn visible(view_proj: &Mat4, lo: Vec3, hi: Vec3) -> bool {
    let corners: Vec<Vec4> = (0..8)
        .map(|i| {
            let p = Vec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            *view_proj * p.extend(1.0)
        })
        .collect();
    let outside = |f: &dyn Fn(&Vec4) -> bool| corners.iter().all(f);
    !(outside(&|c| c.x < -c.w)
        || outside(&|c| c.x > c.w)
        || outside(&|c| c.y < -c.w)
        || outside(&|c| c.y > c.w)
        || outside(&|c| c.z < 0.0)
        || outside(&|c| c.z > c.w))
}

/// The screen-space error of a node in pixels (infinite from inside its cube).
fn error_px(n: &TreeNode, eye: &Eye) -> f32 {
    let centre = (n.lo + n.hi) * 0.5;
    let radius = (n.hi - n.lo).length() * 0.5;
    let d = (eye.position - centre).length() - radius;
    if d <= 0.0 {
        f32::INFINITY
    } else {
        n.spacing() / d * eye.focal_px
    }
}

#[derive(PartialEq)]
struct Candidate(f32, usize);

impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
    }
}

/// The nodes to show, coarse first (each after its parent), each with the points of it to
/// draw: at most `budget` points and `max_nodes` nodes, refined while a node's error exceeds
/// `target_px`, no deeper than `max_level`. The first node that does not fit whole is
/// taken in part (the points left in the budget: the loader stores a node's points so that
/// every prefix spreads over it) and ends the selection.
pub fn select(
    tree: &Tree,
    eye: &Eye,
    budget: u64,
    max_nodes: usize,
    target_px: f32,
    max_level: i32,
) -> Vec<(usize, u32)> {
    let mut out = Vec::new();
    let Some(root) = tree.root else { return out };
    let mut heap = BinaryHeap::new();
    heap.push(Candidate(error_px(&tree.nodes[root], eye), root));
    let mut points = 0u64;
    while let Some(Candidate(_, i)) = heap.pop() {
        let n = &tree.nodes[i];
        if !visible(&eye.view_proj, n.lo, n.hi) && i != root {
            continue;
        }
        let p = u64::from(n.node.points);
        if out.len() >= max_nodes {
            continue;
        }
        if points + p > budget {
            let part = u32::try_from(budget - points).unwrap_or(u32::MAX);
            if part > 0 {
                out.push((i, part));
            }
            break;
        }
        points += p;
        out.push((i, n.node.points));
        if error_px(n, eye) > target_px {
            for &c in &n.children {
                if tree.nodes[c].node.level <= max_level {
                    heap.push(Candidate(error_px(&tree.nodes[c], eye), c));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A full octree of `levels` levels over the cube 0..8, `points` per node.
    fn full(levels: i32, points: u32) -> Tree {
        let mut nodes = Vec::new();
        for level in 0..levels {
            let k = 1 << level;
            for x in 0..k {
                for y in 0..k {
                    for z in 0..k {
                        nodes.push(CopcNode {
                            level,
                            xyz: [x, y, z],
                            offset: 0,
                            bytes: 0,
                            points,
                        });
                    }
                }
            }
        }
        Tree::new(&nodes, [4.0; 3], 4.0, [0.0; 3])
    }

    fn eye_at(position: Vec3, target: Vec3) -> Eye {
        let view = Mat4::look_at_rh(position, target, Vec3::Z);
        let proj = Mat4::perspective_rh(45f32.to_radians(), 1.0, 0.1, 1000.0);
        Eye {
            view_proj: proj * view,
            position,
            focal_px: 800.0 / (2.0 * (22.5f32.to_radians()).tan()),
        }
    }

    #[test]
    fn the_tree_links_children_to_parents_and_places_cubes() {
        let t = full(3, 10);
        assert_eq!(t.nodes.len(), 1 + 8 + 64);
        let root = t.root.unwrap();
        assert_eq!(t.nodes[root].children.len(), 8);
        assert_eq!((t.nodes[root].lo, t.nodes[root].hi), (Vec3::ZERO, Vec3::splat(8.0)));
        let n = t
            .nodes
            .iter()
            .find(|n| n.node.level == 2 && n.node.xyz == [3, 0, 1])
            .unwrap();
        assert_eq!((n.lo, n.hi), (Vec3::new(6.0, 0.0, 2.0), Vec3::new(8.0, 2.0, 4.0)));
        assert!(t
            .nodes
            .iter()
            .filter(|n| n.node.level == 1)
            .all(|n| n.children.len() == 8));
    }

    #[test]
    fn near_nodes_are_refined_first_and_far_ones_stay_coarse() {
        let t = full(4, 1000);
        // Close to the corner at the origin, looking at the cube's centre.
        let eye = eye_at(Vec3::new(-1.0, -1.0, -1.0), Vec3::splat(4.0));
        let s: Vec<usize> = select(&t, &eye, 40_000, 1000, 1.0, 30)
            .into_iter()
            .map(|(i, _)| i)
            .collect();
        assert_eq!(s[0], t.root.unwrap());
        assert_eq!(s.len(), 40, "the budget holds 40 nodes of 1,000");
        // Every chosen node's parent was chosen before it.
        for (k, &i) in s.iter().enumerate() {
            let n = &t.nodes[i].node;
            if n.level > 0 {
                let parent = s[..k]
                    .iter()
                    .any(|&j| t.nodes[j].node.level == n.level - 1 && t.nodes[j].node.xyz == n.xyz.map(|c| c >> 1));
                assert!(parent, "node {n:?} before its parent");
            }
        }
        let deep: Vec<_> = s.iter().filter(|&&i| t.nodes[i].node.level == 3).collect();
        assert!(!deep.is_empty());
        assert!(
            deep.iter().all(|&&i| t.nodes[i].node.xyz.iter().all(|&c| c < 4)),
            "the deepest nodes lie near the eye"
        );
    }

    #[test]
    fn a_far_eye_needs_only_the_root_and_a_level_cap_holds() {
        let t = full(4, 1000);
        let far = eye_at(Vec3::splat(5_000.0), Vec3::splat(4.0));
        assert_eq!(select(&t, &far, u64::MAX, 1000, 1.0, 30), vec![(t.root.unwrap(), 1000)]);
        let near = eye_at(Vec3::new(-1.0, -1.0, -1.0), Vec3::splat(4.0));
        let capped = select(&t, &near, u64::MAX, 10_000, 0.01, 1);
        assert_eq!(capped.len(), 9, "root and level 1 only");
    }

    #[test]
    fn a_node_beyond_the_budget_is_taken_in_part_and_ends_the_selection() {
        let t = full(3, 1000);
        let near = eye_at(Vec3::new(-1.0, -1.0, -1.0), Vec3::splat(4.0));
        assert_eq!(select(&t, &near, 300, 1000, 0.01, 30), vec![(t.root.unwrap(), 300)]);
        let s = select(&t, &near, 2_500, 1000, 0.01, 30);
        assert_eq!(s.iter().map(|p| p.1).collect::<Vec<_>>(), [1000, 1000, 500]);
        assert_eq!(select(&t, &near, 0, 1000, 0.01, 30), vec![]);
    }

    #[test]
    fn nodes_behind_the_camera_are_culled() {
        let t = full(3, 10);
        // Inside the cube's low half, looking towards -x: the high-x children are behind.
        let eye = eye_at(Vec3::new(3.0, 4.0, 4.0), Vec3::new(-10.0, 4.0, 4.0));
        let s: Vec<usize> = select(&t, &eye, u64::MAX, 10_000, 0.0, 30)
            .into_iter()
            .map(|(i, _)| i)
            .collect();
        let behind = s
            .iter()
            .filter(|&&i| t.nodes[i].node.level == 2 && t.nodes[i].node.xyz[0] == 3)
            .count();
        assert_eq!(behind, 0);
        assert!(s
            .iter()
            .any(|&i| t.nodes[i].node.level == 2 && t.nodes[i].node.xyz[0] == 0));
    }
}

//! Deterministic test scenes: the same `(scene, n, seed)` always gives the same points, on
//! every machine (integer hashing only, then one float conversion). Used by the tests, the
//! benchmarks and `pcresample demo`.

#![allow(clippy::cast_possible_truncation, reason = "indices into short tables")]

use std::f64::consts::TAU;

/// SplitMix64 hash of a counter: the scene generators' random numbers.
#[derive(Debug, Clone)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed ^ 0x9e37_79b9_7f4a_7c15)
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.unit().max(1e-300);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
    }

    /// Uniform integer below `n`.
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n.max(1)
    }
}

/// The built-in scenes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scene {
    /// Uniform in the unit cube.
    UniformCube,
    /// Uniform on the surface of the unit cube.
    Cube,
    /// Uniform on the unit sphere.
    Sphere,
    /// Uniform on a unit square in z = 0.
    Plane,
    /// Evenly spaced on a segment of length 1.
    Line,
    /// A small city block: ground, street, box buildings with flat roofs (~100 m).
    City,
    /// Two unit squares meeting at a 120 degree fold.
    Hinge,
    /// The lateral surface of a cone (unit base radius and height).
    Cone,
    /// The unit sphere with Gaussian noise (σ = 0.01 unless given).
    NoisySphere,
}

impl Scene {
    /// Every scene, by name.
    pub const ALL: &'static [(&'static str, Scene)] = &[
        ("uniform-cube", Scene::UniformCube),
        ("cube", Scene::Cube),
        ("sphere", Scene::Sphere),
        ("plane", Scene::Plane),
        ("line", Scene::Line),
        ("city", Scene::City),
        ("hinge", Scene::Hinge),
        ("cone", Scene::Cone),
        ("noisy-sphere", Scene::NoisySphere),
    ];

    /// The scene called `name`.
    pub fn by_name(name: &str) -> Option<Self> {
        Self::ALL.iter().find(|(n, _)| *n == name).map(|&(_, s)| s)
    }
}

/// `n` points of `scene` from `seed`.
pub fn generate(scene: Scene, n: usize, seed: u64) -> Vec<[f64; 3]> {
    stream(scene, n, seed, 0.0).collect()
}

/// The same points as [`generate`] one at a time (constant memory, for 10^8 points), with
/// Gaussian noise of standard deviation `noise` added to every coordinate when it is > 0.
pub fn stream(scene: Scene, n: usize, seed: u64, noise: f64) -> Points {
    Points {
        scene,
        n,
        i: 0,
        noise,
        rng: SplitMix::new(seed),
        boxes: if scene == Scene::City { city_boxes() } else { Vec::new() },
    }
}

/// Iterator over a scene's points (see [`stream`]).
#[derive(Debug, Clone)]
pub struct Points {
    scene: Scene,
    n: usize,
    i: usize,
    noise: f64,
    rng: SplitMix,
    boxes: Vec<([f64; 3], [f64; 3])>,
}

impl Iterator for Points {
    type Item = [f64; 3];

    fn next(&mut self) -> Option<[f64; 3]> {
        if self.i >= self.n {
            return None;
        }
        let (i, n) = (self.i, self.n);
        self.i += 1;
        let r = &mut self.rng;
        let mut p = match self.scene {
            Scene::UniformCube => [r.unit(), r.unit(), r.unit()],
            Scene::Cube => cube_face_point(r, [0.0; 3], [1.0; 3]),
            Scene::Sphere | Scene::NoisySphere => sphere_point(r),
            Scene::Plane => [r.unit(), r.unit(), 0.0],
            Scene::Line => {
                let t = i as f64 / (n.max(2) - 1) as f64;
                [t, 0.5 * t, 0.25 * t]
            }
            Scene::City => city_point(r, &self.boxes),
            Scene::Hinge => {
                let (u, v) = (r.unit(), r.unit());
                if r.below(2) == 0 {
                    [u, v, 0.0]
                } else {
                    let a = 60f64.to_radians();
                    [-u * a.cos(), v, u * a.sin()]
                }
            }
            Scene::Cone => {
                // Lateral surface of a cone, apex at z = 1, unit base radius: the radius
                // grows as the square root of a uniform number (uniform by area).
                let t = r.unit().sqrt();
                let a = r.range(0.0, TAU);
                [t * a.cos(), t * a.sin(), 1.0 - t]
            }
        };
        let sigma = if self.scene == Scene::NoisySphere && self.noise == 0.0 {
            0.01
        } else {
            self.noise
        };
        if sigma > 0.0 {
            for c in &mut p {
                *c += sigma * r.normal();
            }
        }
        Some(p)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let left = self.n - self.i;
        (left, Some(left))
    }
}

fn sphere_point(r: &mut SplitMix) -> [f64; 3] {
    let z = r.range(-1.0, 1.0);
    let t = r.range(0.0, TAU);
    let s = (1.0 - z * z).sqrt();
    [s * t.cos(), s * t.sin(), z]
}

/// Uniform on the surface of the box lo..hi (faces weighted by area).
fn cube_face_point(r: &mut SplitMix, lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
    let e = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let areas = [e[1] * e[2], e[0] * e[2], e[0] * e[1]];
    let total = 2.0 * (areas[0] + areas[1] + areas[2]);
    let mut pick = r.unit() * total;
    let mut axis = 0;
    while axis < 2 && pick >= 2.0 * areas[axis] {
        pick -= 2.0 * areas[axis];
        axis += 1;
    }
    let mut p = [0.0; 3];
    for (a, v) in p.iter_mut().enumerate() {
        *v = lo[a] + e[a] * r.unit();
    }
    p[axis] = if pick < areas[axis] { lo[axis] } else { hi[axis] };
    p
}

/// The buildings of the city scene: (lower corner, upper corner) of each box.
pub fn city_boxes() -> Vec<([f64; 3], [f64; 3])> {
    let mut layout = SplitMix::new(7);
    let mut boxes = Vec::new();
    for bx in 0..4 {
        for by in 0..3 {
            let x0 = 5.0 + 24.0 * f64::from(bx) + layout.range(0.0, 4.0);
            let y0 = 5.0 + 30.0 * f64::from(by) + layout.range(0.0, 4.0);
            let w = layout.range(8.0, 16.0);
            let d = layout.range(8.0, 20.0);
            let h = layout.range(6.0, 30.0);
            boxes.push(([x0, y0, 0.0], [x0 + w, y0 + d, h]));
        }
    }
    boxes
}

/// Distance from p to the nearest edge of a city building (the 12 edges of each box,
/// including where walls meet the ground): the ground truth of the contours.
pub fn city_edge_distance(p: [f64; 3]) -> f64 {
    let mut best = f64::INFINITY;
    for (lo, hi) in city_boxes() {
        for axis in 0..3 {
            // Edges parallel to `axis`: the other two coordinates at a corner of the box.
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let along = p[axis].clamp(lo[axis], hi[axis]) - p[axis];
            for ca in [lo[a], hi[a]] {
                for cb in [lo[b], hi[b]] {
                    let d = (along * along + (p[a] - ca).powi(2) + (p[b] - cb).powi(2)).sqrt();
                    best = best.min(d);
                }
            }
        }
    }
    best
}

/// One point of the city: ground with a street (35%), or a wall or flat roof of a box
/// building, about 100 m across.
fn city_point(r: &mut SplitMix, boxes: &[([f64; 3], [f64; 3])]) -> [f64; 3] {
    if r.unit() < 0.35 {
        [r.range(0.0, 100.0), r.range(0.0, 100.0), 0.0]
    } else {
        let (lo, hi) = boxes[r.below(boxes.len() as u64) as usize];
        let mut p = cube_face_point(r, lo, hi);
        if p[2] == 0.0 {
            p[2] = hi[2];
        }
        p
    }
}

/// `n` pseudo-random points in the box [0, 1) x [0, 1) x [0, `depth`), from `seed`: the unit
/// tests' clouds (an LCG, so that they need no scene).
#[cfg(test)]
pub(crate) fn box_points(n: usize, seed: u64, depth: f32) -> Vec<[f32; 3]> {
    let mut s = seed;
    let mut next = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n).map(|_| [next(), next(), next() * depth]).collect()
}

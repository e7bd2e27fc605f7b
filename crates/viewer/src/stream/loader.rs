//! The background loader: worker threads decode the nodes the frame wants, most wanted
//! first, and hand back their points in the render frame with their scores and colours
//! (the UI thread only uploads them). The wanted list is replaced every frame, so a node
//! the camera has left is not decoded.

use pcresample_core::io::{CopcFile, Table};
use std::collections::{HashSet, VecDeque};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Condvar, Mutex};

/// A decoded node.
#[derive(Debug)]
pub struct Loaded {
    /// Its index in the file's node list.
    pub node: usize,
    /// Positions in the render frame (coordinates minus the origin).
    pub positions: Vec<[f32; 3]>,
    /// Its points' `score` extra bytes, else their elevation.
    pub scores: Vec<f32>,
    /// Packed RGBA8 colours (grey without colour).
    pub rgb: Vec<u32>,
    /// Every attribute, for picking.
    pub table: Table,
    /// The table row of each point above (they are stored in [`spread_order`]).
    pub rows: Vec<u32>,
}

/// An order of `n` points whose every prefix spreads over all of them: by a hash of the
/// index (the file stores a node's points in Morton order, whose prefixes are one corner).
pub fn spread_order(n: usize) -> Vec<u32> {
    let hash = |i: u32| {
        let mut z = u64::from(i).wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    let mut order: Vec<u32> = (0..u32::try_from(n).unwrap_or(u32::MAX)).collect();
    order.sort_unstable_by_key(|&i| hash(i));
    order
}

#[derive(Default)]
struct Queue {
    wanted: VecDeque<usize>,
    busy: HashSet<usize>,
    stop: bool,
}

/// The worker threads and their queue.
pub struct Loader {
    shared: Arc<(Mutex<Queue>, Condvar)>,
    rx: Receiver<(usize, Result<Loaded, String>)>,
}

/// The render-frame point data of a node's table, in [`spread_order`].
pub fn prepare(node: usize, table: Table, origin: [f64; 3]) -> Loaded {
    let rows = spread_order(table.len());
    #[allow(clippy::cast_possible_truncation, reason = "render-frame coordinates")]
    let positions: Vec<[f32; 3]> = rows
        .iter()
        .map(|&r| {
            let p = table.xyz[r as usize];
            [0, 1, 2].map(|a| (p[a] - origin[a]) as f32)
        })
        .collect();
    let scores = match table.column("score") {
        Some(c) => {
            let all = c.to_f32();
            rows.iter().map(|&r| all[r as usize]).collect()
        }
        None => positions.iter().map(|p| p[2]).collect(),
    };
    let rgb = match table.rgb() {
        Some(c) => {
            let packed = crate::attributes::pack_rgb(&c);
            rows.iter().map(|&r| packed[r as usize]).collect()
        }
        None => vec![0xffb0_b0b0; positions.len()],
    };
    Loaded {
        node,
        positions,
        scores,
        rgb,
        table,
        rows,
    }
}

impl Loader {
    /// Starts `threads` workers on `file`; `wake` is called after each node (a repaint).
    pub fn start(
        file: Arc<CopcFile>,
        origin: [f64; 3],
        threads: usize,
        wake: impl Fn() + Send + Sync + 'static,
    ) -> Self {
        let shared: Arc<(Mutex<Queue>, Condvar)> = Arc::default();
        let (tx, rx): (Sender<(usize, Result<Loaded, String>)>, _) = channel();
        let wake = Arc::new(wake);
        for _ in 0..threads.max(1) {
            let (shared, tx, file, wake) = (shared.clone(), tx.clone(), file.clone(), wake.clone());
            std::thread::spawn(move || loop {
                let node = {
                    let (lock, cv) = &*shared;
                    let mut q = lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    loop {
                        if q.stop {
                            return;
                        }
                        if let Some(n) = q.wanted.pop_front() {
                            q.busy.insert(n);
                            break n;
                        }
                        q = cv.wait(q).unwrap_or_else(std::sync::PoisonError::into_inner);
                    }
                };
                let result = file
                    .read_node(&file.nodes()[node])
                    .map(|t| prepare(node, t, origin))
                    .map_err(|e| e.to_string());
                if tx.send((node, result)).is_err() {
                    return;
                }
                wake();
            });
        }
        Self { shared, rx }
    }

    /// Replaces the queue with `nodes` (most wanted first; nodes being decoded stay so).
    pub fn want(&self, nodes: &[usize]) {
        let (lock, cv) = &*self.shared;
        let mut q = lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        let busy = q.busy.clone();
        q.wanted = nodes.iter().copied().filter(|n| !busy.contains(n)).collect();
        cv.notify_all();
    }

    /// Nodes queued or being decoded.
    pub fn pending(&self) -> usize {
        let q = self.shared.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        q.wanted.len() + q.busy.len()
    }

    /// Whether `node` is being decoded.
    pub fn is_busy(&self, node: usize) -> bool {
        let q = self.shared.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        q.busy.contains(&node)
    }

    /// Every node decoded (or failed, with the reason) since the last call.
    pub fn poll(&self) -> Vec<(usize, Result<Loaded, String>)> {
        let out: Vec<_> = self.rx.try_iter().collect();
        if !out.is_empty() {
            let mut q = self.shared.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            for (node, _) in &out {
                q.busy.remove(node);
            }
        }
        out
    }
}

impl Drop for Loader {
    fn drop(&mut self) {
        let (lock, cv) = &*self.shared;
        lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner).stop = true;
        cv.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_prefix_of_the_spread_order_covers_the_whole_run() {
        let o = spread_order(10_000);
        let mut sorted = o.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..10_000).collect::<Vec<u32>>(), "a permutation");
        // The first 1% of the order falls in every tenth of the run.
        let mut tenths = [0; 10];
        for &i in &o[..100] {
            tenths[i as usize / 1000] += 1;
        }
        assert!(tenths.iter().all(|&k| (3..=20).contains(&k)), "{tenths:?}");
    }

    #[test]
    fn prepared_points_keep_their_rows() {
        let table = Table {
            xyz: (0..50).map(|i| [f64::from(i), 0.0, 1.0]).collect(),
            columns: vec![pcresample_core::io::Column {
                name: "score".into(),
                ty: pcresample_core::io::ScalarType::F32,
                data: (0..50).flat_map(|i| (i as f32 * 2.0).to_le_bytes()).collect(),
            }],
            format: pcresample_core::io::Format::Ply,
            skipped: 0,
        };
        let l = prepare(3, table, [10.0, 0.0, 0.0]);
        for (k, &r) in l.rows.iter().enumerate() {
            assert_eq!(l.positions[k], [r as f32 - 10.0, 0.0, 1.0]);
            assert_eq!(l.scores[k], r as f32 * 2.0);
        }
    }
}

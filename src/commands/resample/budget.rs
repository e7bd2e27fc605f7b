//! How large the tiles of a run over `--memory` are: the in-memory job's size estimated from
//! the input files, and each tiled job's cost (what one tile pass and the whole cloud's part
//! hold), measured at 10^8 points.

use crate::args::TileArgs;
use pcresample::io::Format;
use std::path::Path;

/// Bytes a point that the in-memory job takes per byte of input, by format (measured on
/// the default job: 66 to 78 bytes a point of a 12-byte PLY record, so about 6 times the
/// file; a LAZ file is some 5 times smaller than its records).
fn memory_per_file_byte(format: Format) -> u64 {
    match format {
        Format::Laz => 30,
        _ => 6,
    }
}

/// The machine's available memory (Linux: MemAvailable), if known.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Tiles that fit the memory budget (`--memory`, else the machine's available memory) when
/// the in-memory job on `input` would not fit it, else `None`.
pub(crate) fn by_memory(input: &Path, tiling: &TileArgs, cost: TileCost) -> Option<usize> {
    by_memory_of(&[input.to_path_buf()], tiling, cost)
}

/// What a tiled job holds, for sizing its tiles from the memory budget: half the budget
/// left beside what the job holds for the whole cloud while its tiles run goes to one
/// tile pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TileCost {
    /// How many times `resample`'s memory the job takes in memory (whether it fits).
    pub(crate) times: u64,
    /// Bytes a tile pass holds a point of its tile, halo included, with room to spare.
    pub(crate) tile: u64,
    /// Bytes a point of the whole cloud held beside the tile passes.
    pub(crate) beside: u64,
    /// Bytes a point of the whole cloud the job holds at its peak whatever the tiles (the
    /// merge, the draw, the moved points): a budget below that is warned of.
    pub(crate) whole: u64,
}

/// `resample` and `score`: a scores pass measured about 42 bytes a point read (10^8 points
/// in tiles of 8.8M, 9.7M read with the halo; BENCHMARKS.md), counted twice over, beside
/// the merge's 8 bytes a point. Larger tiles read fewer halo points: at 10^8 points under
/// 2 GiB, tiles of 8.8M took 94 s where tiles of 2.2M took 104-119 s, at the same peak (the
/// sampler's: 14 bytes a point at 10^8).
pub(crate) const SCORES: TileCost = TileCost {
    times: 1,
    tile: 90,
    beside: 8,
    whole: 14,
};
/// `denoise`: a denoising pass measured about 38 bytes a point read, beside 15 bytes a
/// point of the whole cloud (the moved coordinates, a flag each and what the first passes
/// left; 10^8 points in tiles of 8.8M, BENCHMARKS.md).
pub(crate) const MOVES: TileCost = TileCost {
    times: 1,
    tile: 90,
    beside: 15,
    whole: 15,
};
/// `lod`: its in-memory build takes about twice resample's memory (167 bytes a point at
/// 1M); its tiles keep the first sizing (150 bytes a point on a quarter of the room beside
/// the merge), not measured at scale.
pub(crate) const LOD: TileCost = TileCost {
    times: 2,
    tile: 300,
    beside: 8,
    whole: 8,
};

/// [`by_memory`] for a job on `inputs` (read as one cloud).
pub(crate) fn by_memory_of(inputs: &[std::path::PathBuf], tiling: &TileArgs, cost: TileCost) -> Option<usize> {
    let budget = tiling.memory.or_else(available_memory)?;
    let mut need = 0u64;
    for input in inputs {
        let format = Format::of(input).ok()?;
        let bytes = std::fs::metadata(input).map(|m| m.len()).unwrap_or(0);
        need = need.saturating_add(bytes.saturating_mul(memory_per_file_byte(format)));
    }
    let input = inputs.first()?;
    let need = need.saturating_mul(cost.times);
    if need <= budget {
        return None;
    }
    // About 70 bytes a point in memory: the points of the whole input.
    let records = need / cost.times / 70;
    let room = budget.saturating_sub(records.saturating_mul(cost.beside)) / 2;
    let points = usize::try_from(room / cost.tile).unwrap_or(usize::MAX).max(100_000);
    log::warn!(
        "{}: about {} MiB in memory, over the budget of {} MiB: running in tiles of {points} points (--tile-points sets the size)",
        input.display(),
        need >> 20,
        budget >> 20
    );
    if let Some(floor) = short_of(budget, records, points as u64, cost) {
        log::warn!(
            "{}: even in tiles the job holds at least {} MiB for the whole cloud (its scores, sample or moved points, beside one tile), over the budget of {} MiB: it will use more than --memory",
            input.display(),
            floor >> 20,
            budget >> 20
        );
    }
    Some(points)
}

/// The least a tiled job of `cost` on about `records` points in tiles of `points` holds
/// (its peak for the whole cloud, or its part beside one tile pass), when over `budget`.
fn short_of(budget: u64, records: u64, points: u64, cost: TileCost) -> Option<u64> {
    let whole = records.saturating_mul(cost.whole);
    let beside = records
        .saturating_mul(cost.beside)
        .saturating_add(points.saturating_mul(cost.tile) / 2);
    let floor = whole.max(beside);
    (floor > budget).then_some(floor)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The budget sizes the tiles: none when the job fits, else half the room beside what
    /// the job holds for the whole cloud goes to one tile pass at its bytes a point; `lod`
    /// as before.
    #[test]
    fn the_memory_budget_sizes_the_tiles_by_the_jobs_cost() {
        let dir = std::env::temp_dir().join(format!("pcresample-tile-cost-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let input = dir.join("cloud.ply");
        // A sparse file the size of 10^8 PLY points (12 bytes each): 6,866 MiB in memory.
        let file = std::fs::File::create(&input).expect("file");
        file.set_len(1_200_000_000).expect("size");
        let tiling = |memory: u64| TileArgs {
            tile_points: None,
            memory: Some(memory),
        };
        let gib = 1u64 << 30;
        assert_eq!(by_memory(&input, &tiling(8 * gib), SCORES), None, "fits 8 GiB");
        // 2 GiB: the merge holds 8 bytes of each of about 10^8 points.
        let room = (2 * gib - 1_200_000_000 * 6 / 70 * 8) / 2;
        let scores = by_memory(&input, &tiling(2 * gib), SCORES).expect("tiles");
        assert_eq!(scores as u64, room / 90);
        assert!((7_000_000..8_000_000).contains(&scores), "{scores}");
        // denoise holds 15 bytes a point beside its tiles.
        let moves = by_memory(&input, &tiling(2 * gib), MOVES).expect("tiles");
        assert_eq!(moves as u64, (2 * gib - 1_200_000_000 * 6 / 70 * 15) / 2 / 90);
        assert!((3_000_000..4_000_000).contains(&moves), "{moves}");
        // lod's build takes twice the memory: 8 GiB no longer fits; its tiles as first sized.
        let lod = by_memory_of(std::slice::from_ref(&input), &tiling(8 * gib), LOD).expect("tiles");
        assert_eq!(lod as u64, (8 * gib - 1_200_000_000 * 6 / 70 * 8) / 4 / 150);
        // Never tiles below 100,000 points, however small the budget.
        assert_eq!(by_memory(&input, &tiling(1 << 20), SCORES), Some(100_000));
        // Under 2 GiB no warning; a budget below what the whole cloud's part holds is one.
        let records = 1_200_000_000 * 6 / 70;
        assert_eq!(short_of(2 * gib, records, scores as u64, SCORES), None);
        assert_eq!(short_of(gib, records, scores as u64, SCORES), Some(records * 14));
        // The merge beside a tile of the least size (100,000 points) over a tiny budget.
        assert_eq!(short_of(1 << 20, 10_000, 100_000, SCORES), Some(80_000 + 4_500_000));
        assert_eq!(short_of(2 * gib, records, moves as u64, MOVES), None);
        std::fs::remove_dir_all(&dir).ok();
    }
}

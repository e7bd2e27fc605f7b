// knn_search.wgsl: exact k nearest other points of every row of a chunk, ordered by
// (squared distance, point index), optionally limited to a radius (the capped radius graph).
// The search starts at the finest level whose cell around the query holds more than k
// points, one level below it, and climbs levels until the k-th distance is below the
// distance the scanned block covers. A candidate seen again after a climb is recognised by
// a binary search of the sorted list. A full list at distance 0 (duplicates) ends the
// search at once. Results go to edges[local * k + t] as
// (sorted neighbour index, bitcast squared distance); missing slots hold NO_NEIGHBOR.
// Mirror: graph::cpu::search::knn_row.

@group(0) @binding(7) var<storage, read> perm: array<u32>;               // n: sorted -> input index
@group(0) @binding(8) var<storage, read_write> edges: array<vec2<u32>>;  // rows * k

// Mirror: consts::MAX_LIST.
const MAX_LIST: u32 = 128u;

var<private> best_d: array<f32, MAX_LIST>;
var<private> best_j: array<u32, MAX_LIST>;
var<private> best_o: array<u32, MAX_LIST>;

fn before(d: f32, o: u32, t: u32) -> bool {
    return d < best_d[t] || (d == best_d[t] && o < best_o[t]);
}

// Points in the level-l cell holding grid coordinate g.
fn own_count(g: vec3<f32>, l: u32) -> u32 {
    let c = vec3<i32>(fine_cell(g, params.bits) >> vec3<u32>(l));
    let r = cell_range(c, l);
    return r.y - r.x;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn knn_search(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = served_row(linear_index(gid, params.groups_x));
    if local == NO_RANGE {
        return;
    }
    let head = state.rows[2u * local];
    let flags = head.x >> 16u;
    if (flags & FLAG_DONE) != 0u {
        return;
    }
    budget_left = params.budget;
    let k = params.k;
    let i = params.row0 + local;
    let q = point(i);
    let g = grid_coord(q, params.origin.xyz, params.origin.w);
    var level: u32;
    var cur: Cursor;
    var count: u32;
    var b: vec3<i32>;
    if (flags & FLAG_STARTED) == 0u {
        // Smallest level whose own cell holds k + 1 points (binary search over levels).
        var lo = 0u;
        var hi = params.max_level;
        while lo < hi {
            budget_left = budget_left - 1u;
            let mid = (lo + hi) / 2u;
            if own_count(g, mid) > k {
                hi = mid;
            } else {
                lo = mid + 1u;
            }
        }
        level = min(lo, params.start_level);
        if level > 0u {
            level = level - 1u;
        }
        cur = Cursor(0u, NO_RANGE, 0u);
        count = 0u;
        b = first_block(g, level);
    } else {
        let tail = state.rows[2u * local + 1u];
        level = head.x & 0xffffu;
        cur = Cursor(head.y, head.z, head.w);
        count = tail.x;
        b = vec3<i32>(bitcast<i32>(tail.y), bitcast<i32>(tail.z), bitcast<i32>(tail.w));
        for (var t = 0u; t < count; t = t + 1u) {
            let e = edges[local * k + t];
            best_j[t] = e.x;
            best_d[t] = bitcast<f32>(e.y);
            best_o[t] = perm[e.x];
        }
    }
    let reserve = 2u * k + 80u;
    loop {
        if cur.cell < 8u {
            if budget_left < reserve {
                save_state(local, level, FLAG_STARTED, cur.cell, cur.pos, cur.end, count, b);
                for (var t = 0u; t < count; t = t + 1u) {
                    edges[local * k + t] = vec2<u32>(best_j[t], bitcast<u32>(best_d[t]));
                }
                defer_row(local);
                return;
            }
            let j = step(&cur, b, level);
            if j == NO_RANGE || j == i {
                continue;
            }
            let d = dist2(q, point(j));
            if d > params.extra.z {
                continue;
            }
            if count == k && d > best_d[k - 1u] {
                continue;
            }
            let o = perm[j];
            if count == k && !before(d, o, k - 1u) {
                continue;
            }
            // Binary search of the insertion slot; an equal entry is this same point seen
            // again from the coarser block.
            var lo = 0u;
            var hi = count;
            while lo < hi {
                budget_left = budget_left - 1u;
                let mid = (lo + hi) / 2u;
                if before(d, o, mid) {
                    hi = mid;
                } else {
                    lo = mid + 1u;
                }
            }
            if lo > 0u && best_o[lo - 1u] == o {
                continue;
            }
            var t = min(count, k - 1u);
            while t > lo {
                budget_left = budget_left - 1u;
                best_d[t] = best_d[t - 1u];
                best_j[t] = best_j[t - 1u];
                best_o[t] = best_o[t - 1u];
                t = t - 1u;
            }
            best_d[lo] = d;
            best_j[lo] = j;
            best_o[lo] = o;
            count = min(count + 1u, k);
            // k neighbours at distance 0: only identical points (one run of this cell, in
            // index order) could tie, and they come later with larger indices. Done.
            if count == k && best_d[k - 1u] == 0.0 {
                break;
            }
            continue;
        }
        // Block done: stop when the list is final, else climb one level.
        let cov = coverage(b, g, level);
        let cov2 = cov * cov;
        let full = count == k && best_d[k - 1u] < cov2;
        if full || params.extra.z < cov2 || cov >= 3.0e38 || level >= params.max_level {
            break;
        }
        b = next_block(b, g, level);
        level = level + 1u;
        cur.cell = 0u;
        cur.pos = NO_RANGE;
    }
    for (var t = 0u; t < k; t = t + 1u) {
        if t < count {
            edges[local * k + t] = vec2<u32>(best_j[t], bitcast<u32>(best_d[t]));
        } else {
            edges[local * k + t] = vec2<u32>(NO_NEIGHBOR, 0u);
        }
    }
    save_state(local, level, FLAG_STARTED | FLAG_DONE, 8u, 0u, 0u, count, b);
}

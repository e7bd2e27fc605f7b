// radius_search.wgsl: all other points within the radius (the paper's graph, uncapped).
// The block is taken at params.block_level, the finest level whose cells are at least twice
// the radius wide, so the nearest-side 2x2x2 block holds the whole ball. Mode 0 counts the
// neighbours of every row (kept in the resume state); mode 1 writes them, in scan order, to
// edges[offsets[local] + t] (chunk-local offsets) as (sorted neighbour index, bitcast squared
// distance). Mirror: graph::cpu::search::radius_row.

@group(0) @binding(7) var<storage, read> offsets: array<u32>;            // rows + 1, chunk-local (mode 1)
@group(0) @binding(8) var<storage, read_write> edges: array<vec2<u32>>;  // this chunk's edges

@compute @workgroup_size(WORKGROUP_SIZE)
fn radius_search(@builtin(global_invocation_id) gid: vec3<u32>) {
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
    let i = params.row0 + local;
    let q = point(i);
    let g = grid_coord(q, params.origin.xyz, params.origin.w);
    let level = params.block_level;
    var cur = Cursor(0u, NO_RANGE, 0u);
    var count = 0u;
    var b = first_block(g, level);
    if (flags & FLAG_STARTED) != 0u {
        cur = Cursor(head.y, head.z, head.w);
        count = state.rows[2u * local + 1u].x;
    }
    var base = 0u;
    if params.mode == RADIUS_FILL {
        base = offsets[local];
    }
    while cur.cell < 8u {
        if budget_left < 80u {
            save_state(local, level, FLAG_STARTED, cur.cell, cur.pos, cur.end, count, b);
            defer_row(local);
            return;
        }
        let j = step(&cur, b, level);
        if j == NO_RANGE || j == i {
            continue;
        }
        let d = dist2(q, point(j));
        if d <= params.extra.z {
            if params.mode == RADIUS_FILL {
                edges[base + count] = vec2<u32>(j, bitcast<u32>(d));
            }
            count = count + 1u;
        }
    }
    save_state(local, level, FLAG_STARTED | FLAG_DONE, 8u, 0u, 0u, count, b);
}

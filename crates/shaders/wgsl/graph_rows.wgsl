// graph_rows.wgsl: the CSR row walk and the graph shift operators, shared by the kernels
// that read a graph (graph_filter, graph_matvec, graph_probes, graph_weights). Prepended
// after common.wgsl; it names the including module's `offsets` (n + 1 global row offsets)
// and `degrees` (n), which every such module binds.

// Row i's edges in a chunk of the CSR that starts at row `row0`: [first, last) in the
// chunk's edge array (the offsets are global, the edges chunk-local).
// Mirror: graph::csr::Graph::row (rows of the CPU graph).
struct RowRange {
    first: u32,
    last: u32,
}

fn row_range(i: u32, row0: u32) -> RowRange {
    let base = offsets[row0];
    return RowRange(offsets[i] - base, offsets[i + 1u] - base);
}

// One edge's term of operator `op`'s row sum (weight w to point j, y_i and y_j the
// signal's values): w y_j for W and the transition matrix, w d_j^-1/2 y_j for the
// normalised adjacency, w (y_i - y_j) for the Laplacian and the high-pass response (the
// difference forms avoid f32 cancellation). Mirror: filter::ops::cpu::matvec_cpu.
fn op_term(op: u32, w: f32, yi: f32, yj: f32, j: u32) -> f32 {
    switch op {
        case OP_NORMALIZED: {
            return w * inv_sqrt_degree(degrees[j]) * yj;
        }
        case OP_LAPLACIAN, OP_HIGH_PASS: {
            return w * (yi - yj);
        }
        default: {
            return w * yj;
        }
    }
}

// Operator `op`'s row sum finished: divided by the row's weight sum (transition and
// high-pass: A = D^-1 W, 0 for an empty row), times d_i^-1/2 (normalised), else as is.
fn op_finish(op: u32, acc: f32, wsum: f32, i: u32) -> f32 {
    if op == OP_TRANSITION || op == OP_HIGH_PASS {
        return select(0.0, acc / wsum, wsum > 0.0);
    }
    if op == OP_NORMALIZED {
        return acc * inv_sqrt_degree(degrees[i]);
    }
    return acc;
}

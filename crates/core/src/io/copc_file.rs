//! A COPC file opened for streaming ([`CopcFile`]): its octree cube and hierarchy read once,
//! then any node's points decoded on demand, one LAZ chunk at a time (the viewer's loader
//! thread reads nodes by screen-space error this way).

use super::copc::{self, Node};
use super::laz::{self, Columns, Head};
use super::{bad, map, Bytes, ReadOptions, Table};
use crate::error::Result;
use ::laz::laszip::LazVlr;
use std::path::{Path, PathBuf};

/// An open COPC file: memory-mapped, hierarchy parsed.
pub struct CopcFile {
    path: PathBuf,
    d: Bytes,
    head: Head,
    vlr: LazVlr,
    centre: [f64; 3],
    halfsize: f64,
    nodes: Vec<Node>,
}

impl std::fmt::Debug for CopcFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CopcFile")
            .field("path", &self.path)
            .field("nodes", &self.nodes.len())
            .finish_non_exhaustive()
    }
}

impl CopcFile {
    /// Opens `path`: an error naming it when it is not a COPC file or its hierarchy is damaged.
    pub fn open(path: &Path) -> Result<Self> {
        let d = map(path)?;
        if d.len() < 375 || &d[..4] != b"LASF" {
            return Err(bad(path, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
        }
        let head = laz::head(path, &d)?;
        let info = copc::info(&d, head.header_size, head.offset).ok_or_else(|| {
            bad(
                path,
                "no COPC info VLR: not a COPC file (write one with `pcresample lod`)",
            )
        })?;
        let nodes = copc::nodes(path, &d, &info, None, None)?;
        let (vlr, _) = laz::laz_vlr(path, &d, &head)?;
        let (centre, halfsize) = info.root();
        Ok(Self {
            path: path.to_owned(),
            d,
            head,
            vlr,
            centre,
            halfsize,
            nodes,
        })
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The root cube: centre and half side.
    pub fn cube(&self) -> ([f64; 3], f64) {
        (self.centre, self.halfsize)
    }

    /// The header's bounding box of the points: (min, max).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let f = |o: usize| super::las::f64_at(&self.d, o);
        ([f(187), f(203), f(219)], [f(179), f(195), f(211)])
    }

    /// Every node with points, in hierarchy order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Points in the whole file.
    pub fn points(&self) -> u64 {
        self.nodes.iter().map(|n| u64::from(n.points)).sum()
    }

    /// The points of `node` (one of [`CopcFile::nodes`]) with every attribute.
    pub fn read_node(&self, node: &Node) -> Result<Table> {
        let chunks = copc::chunks(&self.path, std::slice::from_ref(node), self.head.offset, self.d.len())?;
        let mut records = Vec::new();
        // A panic of the decoder on damaged bytes becomes an error naming the file, off stderr.
        let reached = std::cell::Cell::new(0);
        super::unwind::guarded(&self.path, &reached, || {
            laz::decode_chunks(
                &self.path,
                &self.d,
                &chunks,
                &self.vlr,
                self.head.record,
                &mut |r, _| {
                    records.extend_from_slice(r);
                    Ok(())
                },
            )
        })?;
        let mut t = Columns::new(&self.path, &self.d, &self.head).table(&records, u64::from(node.points))?;
        if t.len() != node.points as usize {
            return Err(bad(
                &self.path,
                format!(
                    "COPC node {}-{:?}: {} points decoded, the hierarchy says {}",
                    node.level,
                    node.xyz,
                    t.len(),
                    node.points
                ),
            ));
        }
        t = t.finish(&self.path, ReadOptions::default().strict)?;
        Ok(t)
    }
}

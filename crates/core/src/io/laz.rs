//! LAZ (LASzip-compressed LAS 1.0–1.4, point formats 0–10), decoded with the `laz` crate,
//! chunk by chunk, on every core.
//!
//! LASzip stores points in one of three layouts, named by the `compressor` field of its VLR:
//! - **1, pointwise** (LASzip 1.0): one arithmetic-coded stream of every point, straight
//!   from the point-data offset; no chunk table, no chunk-table offset.
//! - **2, pointwise-chunked** and **3, layered-chunked** (formats 6–10): the first 8 bytes
//!   of point data are the chunk table's offset, then the chunks (each a fresh coder;
//!   `chunk_size` points each, or any number, "variable", when `chunk_size` is `u32::MAX`),
//!   then the table (byte sizes, and point counts for variable chunks). A streaming writer
//!   that could not seek back leaves -1 there and puts the offset in the file's last 8
//!   bytes; a table may also be missing altogether.
//!
//! With a table, chunks are decoded in parallel (rayon), a few per core at a time, each
//! into its own record buffer. Without one, fixed-size chunks and pointwise streams are
//! decoded in order. The damaged-file checks (table beyond the end of the file, more chunks
//! than bytes, counts that disagree with the header) apply only where the layout promises a
//! table; variable-size chunks cannot be found without one, so there a missing table is an
//! error.
//!
//! The `laz` decoder is given each stream through [`Spliced`], a view that puts a stand-in
//! empty chunk table around the bytes: the decoder then starts at the first compressed
//! byte whatever the file's own table holds, and never allocates for a table read from
//! damaged bytes. Decoded records are turned into columns by the LAS reader
//! ([`super::las::read_raw`]), batch by batch, behind a copy of the file's header with the
//! batch's count, so LAS and LAZ give the same columns; the bounds filter runs per batch, so
//! memory holds the kept points plus a few chunks of records.

use super::laz_layout::{check_layers, plan, Plan};
pub(super) use super::laz_layout::{head, laz_vlr, Chunk, Head};
use super::progress::Progress;
use super::select;
use super::{bad, las, unwind, Format, Table};
use crate::error::Result;

use ::laz::{LasZipDecompressor, LazVlr, LazVlrBuilder};
use rayon::prelude::*;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

/// Points decoded per call to the `laz` decoder (and per batch given to the columns).
const BATCH: u64 = 1 << 16;
/// Chunks with more points than this are decoded in order, batch by batch, not in parallel
/// (a parallel chunk is held whole while it decodes).
const PARALLEL_MAX: u64 = 1 << 20;

/// Stack of the threads that run the `laz` decoder. Its GPS-time decoders (formats 1 and
/// 3–5 with LASzip 2 items, and formats 6–10) call themselves once per switch of time
/// sequence, so damaged data can recurse far deeper than a default 2 MiB stack holds (a
/// stack overflow aborts the process: found by the mutation campaign, `tests/fuzz.rs`). On
/// these stacks the recursion runs out of input first and the read ends as a file error.
/// The stack is reserved address space; only the pages a deep recursion touches are used.
/// A crafted file can still go deeper (the recursion is bounded only by the chunk's size):
/// the fix belongs upstream, in `laz`, and this bound is its workaround here.
const DECODE_STACK: usize = 1 << 30;

/// The decoding threads, as many as rayon's global pool has, each with [`DECODE_STACK`].
fn decode_pool() -> Option<&'static rayon::ThreadPool> {
    static POOL: std::sync::OnceLock<Option<rayon::ThreadPool>> = std::sync::OnceLock::new();
    POOL.get_or_init(|| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(rayon::current_num_threads().max(1))
            .stack_size(DECODE_STACK)
            .thread_name(|i| format!("laz-decode-{i}"))
            .build()
            .ok()
    })
    .as_ref()
}

/// A stream of compressed points behind an 8-byte offset to an empty chunk table (what the
/// `laz` decoder reads first), without copying the points.
struct Spliced<'a> {
    head: [u8; 8],
    body: &'a [u8],
    pos: usize,
}

impl<'a> Spliced<'a> {
    fn new(body: &'a [u8]) -> Self {
        Self {
            head: ((body.len() + 8) as u64).to_le_bytes(),
            body,
            pos: 0,
        }
    }
    fn len(&self) -> usize {
        self.body.len() + 16
    }
}

impl Read for Spliced<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let body_end = 8 + self.body.len();
        let p = self.pos;
        let got = if p < 8 {
            let n = buf.len().min(8 - p);
            buf[..n].copy_from_slice(&self.head[p..p + n]);
            n
        } else if p < body_end {
            let n = buf.len().min(body_end - p);
            buf[..n].copy_from_slice(&self.body[p - 8..p - 8 + n]);
            n
        } else {
            // The empty table: version 0, 0 chunks.
            let n = buf.len().min(self.len().saturating_sub(p));
            buf[..n].fill(0);
            n
        };
        self.pos += got;
        Ok(got)
    }
}

impl Seek for Spliced<'_> {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let from = |base: usize, d: i64| {
            i64::try_from(base)
                .ok()
                .and_then(|b| b.checked_add(d))
                .and_then(|v| usize::try_from(v).ok())
        };
        let p = match to {
            SeekFrom::Start(p) => usize::try_from(p).ok(),
            SeekFrom::End(d) => from(self.len(), d),
            SeekFrom::Current(d) => from(self.pos, d),
        };
        self.pos = p.ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "seek before the start"))?;
        Ok(self.pos as u64)
    }
}

/// The decoder of one run of points, never reading a table of its own.
fn decoder<'a>(
    d: &'a [u8],
    c: &Chunk,
    vlr: &LazVlr,
    chunk_size: u32,
) -> std::result::Result<LasZipDecompressor<'a, Spliced<'a>>, String> {
    let items = vlr.items().clone();
    let run = LazVlrBuilder::new(items).with_fixed_chunk_size(chunk_size).build();
    let body = d.get(c.at..c.at.saturating_add(c.bytes)).unwrap_or_default();
    LasZipDecompressor::new(Spliced::new(body), run).map_err(|e| e.to_string())
}

/// Decodes every point of chunk `c` into one record buffer.
fn decode_whole(d: &[u8], c: &Chunk, vlr: &LazVlr, record: usize) -> std::result::Result<Vec<u8>, String> {
    if vlr.items()[0].version() >= 3 {
        check_layers(vlr, d.get(c.at..c.at + c.bytes).unwrap_or_default(), record, c.points)?;
    }
    let mut dec = decoder(d, c, vlr, u32::MAX - 1)?;
    let mut out = Vec::new();
    let mut done = 0;
    while done < c.points {
        let k = (c.points - done).min(BATCH) as usize;
        let old = out.len();
        out.resize(old + k * record, 0);
        dec.decompress_many(&mut out[old..]).map_err(|e| e.to_string())?;
        done += k as u64;
    }
    Ok(out)
}

/// Decodes the runs of points in file order and gives `sink` each batch of records (and its
/// point count). Chunks decode in parallel, a few per core at a time.
pub(super) fn decode_chunks(
    path: &Path,
    d: &[u8],
    chunks: &[Chunk],
    vlr: &LazVlr,
    record: usize,
    sink: &mut dyn FnMut(&[u8], u64) -> Result<()>,
) -> Result<()> {
    decode_chunks_releasing(path, d, chunks, vlr, record, sink, &|_, _| {})
}

/// [`decode_chunks`], calling `release(from, to)` with the compressed bytes of each wave
/// once it is decoded (a stream drops them from memory).
pub(super) fn decode_chunks_releasing(
    path: &Path,
    d: &[u8],
    chunks: &[Chunk],
    vlr: &LazVlr,
    record: usize,
    sink: &mut dyn FnMut(&[u8], u64) -> Result<()>,
    release: &dyn Fn(usize, usize),
) -> Result<()> {
    let wave = 2 * rayon::current_num_threads().max(1);
    let fail = |c: &Chunk, why: String| {
        bad(
            path,
            format!(
                "corrupted point data: the LAS/LAZ decoder failed after {} points, in the chunk at offset {} ({why})",
                c.first, c.at
            ),
        )
    };
    let mut i = 0;
    while i < chunks.len() {
        if chunks[i].points > PARALLEL_MAX {
            decode_stream(path, d, &chunks[i], vlr, u32::MAX - 1, record, sink)?;
            i += 1;
            continue;
        }
        let mut j = i;
        while j < chunks.len() && j - i < wave && chunks[j].points <= PARALLEL_MAX {
            j += 1;
        }
        let wave_of = || -> Vec<std::result::Result<Vec<u8>, String>> {
            chunks[i..j]
                .par_iter()
                .map(|c| {
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| decode_whole(d, c, vlr, record)))
                        .unwrap_or_else(|p| Err(unwind::message(p.as_ref())))
                })
                .collect()
        };
        let decoded = match decode_pool() {
            Some(pool) => pool.install(wave_of),
            None => return Err(bad(path, "cannot start the LAZ decoding threads")),
        };
        for (c, r) in chunks[i..j].iter().zip(decoded) {
            let records = r.map_err(|why| fail(c, why))?;
            sink(&records, c.points)?;
        }
        release(chunks[i].at, chunks[j - 1].at + chunks[j - 1].bytes);
        i = j;
    }
    Ok(())
}

/// Decodes one run in order, batch by batch (pointwise streams, tables missing, huge chunks).
fn decode_stream(
    path: &Path,
    d: &[u8],
    c: &Chunk,
    vlr: &LazVlr,
    chunk_size: u32,
    record: usize,
    sink: &mut dyn FnMut(&[u8], u64) -> Result<()>,
) -> Result<()> {
    let reached = std::cell::Cell::new(c.first);
    unwind::guarded(path, &reached, || {
        // The decoder runs on its own thread with a deep stack (see [`DECODE_STACK`]) and
        // hands each batch to this one, which feeds `sink`.
        type Batch = std::result::Result<(Vec<u8>, u64), String>;
        std::thread::scope(|scope| {
            let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(2);
            let worker = std::thread::Builder::new()
                .name("laz-decode-stream".into())
                .stack_size(DECODE_STACK)
                .spawn_scoped(scope, move || {
                    let mut dec = match decoder(d, c, vlr, chunk_size) {
                        Ok(dec) => dec,
                        Err(e) => {
                            let _ = tx.send(Err(format!("LAZ decoder: {e}")));
                            return;
                        }
                    };
                    let mut done = 0;
                    while done < c.points {
                        let k = (c.points - done).min(BATCH);
                        let mut buf = vec![0; k as usize * record];
                        if let Err(e) = dec.decompress_many(&mut buf) {
                            let from = c.first + done;
                            let _ = tx.send(Err(format!("points from {from} of {}: {e}", c.first + c.points)));
                            return;
                        }
                        if tx.send(Ok((buf, k))).is_err() {
                            return; // the reader stopped (its sink failed)
                        }
                        done += k;
                    }
                })
                .map_err(|e| bad(path, format!("cannot start the LAZ decoding thread: {e}")))?;
            for batch in rx {
                let (buf, k) = batch.map_err(|why| bad(path, why))?;
                sink(&buf, k)?;
                reached.set(reached.get() + k);
            }
            worker.join().map_err(|p| {
                bad(
                    path,
                    format!(
                        "corrupted point data: the LAZ decoder failed ({})",
                        unwind::message(p.as_ref())
                    ),
                )
            })
        })
    })
}

/// Turns decoded records into a table: the LAS reader on a copy of the header (compression
/// bits cleared, the batch's count) followed by the records.
pub(super) struct Columns<'a> {
    path: &'a Path,
    head: &'a Head,
    buf: Vec<u8>,
}

impl<'a> Columns<'a> {
    pub(super) fn new(path: &'a Path, d: &[u8], head: &'a Head) -> Self {
        let mut buf = d[..head.offset].to_vec();
        buf[104] &= 0x3f;
        Self { path, head, buf }
    }

    pub(super) fn table(&mut self, records: &[u8], n: u64) -> Result<Table> {
        let h = self.head;
        self.buf.truncate(h.offset);
        self.buf[107..111].copy_from_slice(&u32::try_from(n).unwrap_or(u32::MAX).to_le_bytes());
        if h.wide {
            self.buf[247..255].copy_from_slice(&n.to_le_bytes());
        }
        self.buf.extend_from_slice(records);
        let mut t = las::read_raw(self.path, &self.buf, &Progress::default())?;
        t.format = Format::Laz;
        Ok(t)
    }
}

/// Decodes every point of a LAZ file (whatever its layout), giving `sink` each batch of
/// records in file order.
pub(super) fn decode_all(
    path: &Path,
    d: &[u8],
    h: &Head,
    vlr: &LazVlr,
    compressor: u16,
    sink: &mut dyn FnMut(&[u8], u64) -> Result<()>,
    release: &dyn Fn(usize, usize),
) -> Result<()> {
    let plan = plan(path, d, h, vlr, compressor)?;
    let reached = std::cell::Cell::new(0);
    unwind::guarded(path, &reached, || match plan {
        Plan::Chunks(chunks) => decode_chunks_releasing(path, d, &chunks, vlr, h.record, sink, release),
        Plan::Stream { chunk, chunk_size } => decode_stream(path, d, &chunk, vlr, chunk_size, h.record, sink),
    })
}

/// Reads every point of a LAZ file.
pub(super) fn read(path: &Path, d: &[u8], progress: &Progress) -> Result<Table> {
    let h = head(path, d)?;
    let (vlr, compressor) = laz_vlr(path, d, &h)?;
    let mut columns = Columns::new(path, d, &h);
    let mut out: Option<Table> = None;
    let mut decoded = 0u64;
    let total = usize::try_from(h.count).unwrap_or(usize::MAX);
    let mut sink = |records: &[u8], n: u64| {
        let part = columns.table(records, n)?;
        decoded += n;
        progress.at(usize::try_from(decoded).unwrap_or(usize::MAX), total);
        select::append(&mut out, part);
        Ok(())
    };
    decode_all(path, d, &h, &vlr, compressor, &mut sink, &|_, _| {})?;
    match out {
        Some(t) => Ok(t),
        // No point at all: the columns of an empty batch.
        None => columns.table(&[], 0),
    }
}

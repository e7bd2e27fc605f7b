//! The format 6–8 record of a table's point: LAS fields in their places, every other
//! column (and the added ones) as extra bytes after them.

#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "LAS fields are clamped to their ranges before the casts; counts are below 2^32"
)]

use super::super::{Column, ScalarType, Table};

/// Where a column goes in a format 6–8 record.
#[derive(Debug, Clone, Copy)]
enum Slot {
    U8(usize),
    U16(usize),
    I16(usize),
    F64(usize),
    /// `width` bits at `shift` of byte `at`.
    Bits {
        at: usize,
        shift: u8,
        width: u8,
    },
    /// A legacy scan angle rank (whole degrees) as the 0.006° steps of format 6.
    Rank,
    /// A colour channel, `full` the column's full scale.
    Colour {
        at: usize,
        full: f64,
    },
    /// A packed 8-bit colour (PCD `rgb`, `rgba`: red in bits 16-23) as three channels.
    Packed,
}

fn slot_of(name: &str) -> Option<Slot> {
    Some(match name {
        "intensity" => Slot::U16(12),
        "return_number" => Slot::Bits {
            at: 14,
            shift: 0,
            width: 4,
        },
        "number_of_returns" => Slot::Bits {
            at: 14,
            shift: 4,
            width: 4,
        },
        "synthetic" => Slot::Bits {
            at: 15,
            shift: 0,
            width: 1,
        },
        "key_point" => Slot::Bits {
            at: 15,
            shift: 1,
            width: 1,
        },
        "withheld" => Slot::Bits {
            at: 15,
            shift: 2,
            width: 1,
        },
        "overlap" => Slot::Bits {
            at: 15,
            shift: 3,
            width: 1,
        },
        "scanner_channel" => Slot::Bits {
            at: 15,
            shift: 4,
            width: 2,
        },
        "scan_direction" => Slot::Bits {
            at: 15,
            shift: 6,
            width: 1,
        },
        "edge_of_flight_line" => Slot::Bits {
            at: 15,
            shift: 7,
            width: 1,
        },
        "classification" => Slot::U8(16),
        "user_data" => Slot::U8(17),
        "scan_angle" => Slot::I16(18),
        "scan_angle_rank" => Slot::Rank,
        "point_source_id" => Slot::U16(20),
        "gps_time" => Slot::F64(22),
        _ => return None,
    })
}

/// The record layout of a table: format, where each column goes, the extra bytes.
pub(super) struct Layout<'a> {
    pub(super) format: u8,
    pub(super) base: usize,
    mapped: Vec<(&'a Column, Slot)>,
    /// Extra-bytes columns with the names they are written under.
    pub(super) extra: Vec<(&'a Column, String)>,
}

impl<'a> Layout<'a> {
    /// The layout of `table`'s columns and the `added` ones; `unit` names the float colour
    /// columns whose values all lie in [0, 1] (scaled by 65535; see [`unit_colours`]).
    pub(super) fn of(table: &'a Table, added: &'a [Column], unit: &[String]) -> Self {
        let colour_scale = |c: &Column| colour_scale(c, unit.contains(&c.name));
        let colour = ["red", "green", "blue"].map(|c| table.column(c));
        let has_colour = colour.iter().all(Option::is_some);
        let packed = if has_colour {
            None
        } else {
            ["rgb", "rgba"]
                .into_iter()
                .find(|n| table.column(n).is_some_and(|c| c.ty.size() == 4))
        };
        let nir = table.column("nir");
        let format = match (has_colour || packed.is_some(), nir.is_some()) {
            (_, true) => 8,
            (true, false) => 7,
            (false, false) => 6,
        };
        let mut mapped = Vec::new();
        let mut extra = Vec::new();
        for c in &table.columns {
            let slot = match c.name.as_str() {
                "red" | "green" | "blue" if has_colour => {
                    let at = 30 + 2 * ["red", "green", "blue"].iter().position(|n| *n == c.name).unwrap_or(0);
                    Some(Slot::Colour {
                        at,
                        full: colour_scale(c),
                    })
                }
                name if Some(name) == packed => Some(Slot::Packed),
                "nir" => Some(Slot::Colour {
                    at: 36,
                    full: colour_scale(c),
                }),
                name => slot_of(name),
            };
            match slot {
                Some(s) => mapped.push((c, s)),
                None => {
                    let clash = added.iter().any(|a| a.name == c.name);
                    let name = if clash {
                        format!("input_{}", c.name)
                    } else {
                        c.name.clone()
                    };
                    extra.push((c, name));
                }
            }
        }
        extra.extend(added.iter().map(|c| (c, c.name.clone())));
        Self {
            format,
            base: [30, 36, 38][usize::from(format - 6)],
            mapped,
            extra,
        }
    }

    pub(super) fn record_length(&self) -> usize {
        self.base + self.extra.iter().map(|(c, _)| c.ty.size()).sum::<usize>()
    }

    /// Record `i` (of the table) into `out`, X, Y, Z from `ints`.
    pub(super) fn encode(&self, i: usize, ints: [i32; 3], out: &mut [u8]) {
        out.fill(0);
        for (a, v) in ints.iter().enumerate() {
            out[4 * a..4 * a + 4].copy_from_slice(&v.to_le_bytes());
        }
        for (c, slot) in &self.mapped {
            let v = c.get(i);
            match *slot {
                Slot::U8(at) => out[at] = v.round().clamp(0.0, 255.0) as u8,
                Slot::U16(at) => put16(out, at, v.round().clamp(0.0, 65535.0) as u16),
                Slot::I16(at) => put16(out, at, v.round().clamp(-32768.0, 32767.0) as i16 as u16),
                Slot::F64(at) => out[at..at + 8].copy_from_slice(&v.to_le_bytes()),
                Slot::Bits { at, shift, width } => {
                    let mask = (1u8 << width) - 1;
                    out[at] |= ((v.clamp(0.0, 255.0) as u8) & mask) << shift;
                }
                Slot::Rank => put16(out, 18, (v / 0.006).round().clamp(-30000.0, 30000.0) as i16 as u16),
                Slot::Colour { at, full } => put16(out, at, (v * full).round().clamp(0.0, 65535.0) as u16),
                Slot::Packed => {
                    let bits = c.bits32(i);
                    for (k, shift) in [16, 8, 0].into_iter().enumerate() {
                        put16(out, 30 + 2 * k, ((bits >> shift) & 0xff) as u16 * 257);
                    }
                }
            }
        }
        let mut at = self.base;
        for (c, _) in &self.extra {
            let b = c.bytes(i);
            out[at..at + b.len()].copy_from_slice(b);
            at += b.len();
        }
    }
}

fn put16(out: &mut [u8], at: usize, v: u16) {
    out[at..at + 2].copy_from_slice(&v.to_le_bytes());
}

/// The factor to 16 bits of a colour column: 1 for 16-bit values, 257 for 8-bit, 65535 for
/// floats in [0, 1] (`unit`).
fn colour_scale(c: &Column, unit: bool) -> f64 {
    match c.ty {
        ScalarType::U8 | ScalarType::I8 => 257.0,
        ScalarType::F32 | ScalarType::F64 if unit => 65535.0,
        _ => 1.0,
    }
}

/// The float colour columns of `table` (red, green, blue, nir) whose values all lie at or
/// below 1: written scaled by 65535. A file written in parts takes the names every part
/// lists.
pub fn unit_colours(table: &Table) -> Vec<String> {
    table
        .columns
        .iter()
        .filter(|c| matches!(c.name.as_str(), "red" | "green" | "blue" | "nir"))
        .filter(|c| matches!(c.ty, ScalarType::F32 | ScalarType::F64) && (0..c.len()).all(|i| c.get(i) <= 1.0))
        .map(|c| c.name.clone())
        .collect()
}

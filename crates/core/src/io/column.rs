//! Per-point attributes as read: a name, the scalar type the file declared and the values'
//! bytes (little endian, one value per point), so a writer can copy them byte for byte and
//! the filters can read them as f32 signals.

use std::fmt;

/// A scalar type of PLY, PCD, LAS or text columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// Signed 8-bit.
    I8,
    /// Unsigned 8-bit.
    U8,
    /// Signed 16-bit.
    I16,
    /// Unsigned 16-bit.
    U16,
    /// Signed 32-bit.
    I32,
    /// Unsigned 32-bit.
    U32,
    /// Signed 64-bit (PCD `I 8`).
    I64,
    /// Unsigned 64-bit (PCD `U 8`).
    U64,
    /// 32-bit float.
    F32,
    /// 64-bit float.
    F64,
}

impl ScalarType {
    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            Self::I8 | Self::U8 => 1,
            Self::I16 | Self::U16 => 2,
            Self::I32 | Self::U32 | Self::F32 => 4,
            Self::I64 | Self::U64 | Self::F64 => 8,
        }
    }

    /// From a PLY type name (`uchar`, `float32`, ...).
    pub fn from_ply(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Self::I8,
            "uchar" | "uint8" => Self::U8,
            "short" | "int16" => Self::I16,
            "ushort" | "uint16" => Self::U16,
            "int" | "int32" => Self::I32,
            "uint" | "uint32" => Self::U32,
            "float" | "float32" => Self::F32,
            "double" | "float64" => Self::F64,
            "int64" => Self::I64,
            "uint64" => Self::U64,
            _ => return None,
        })
    }

    /// The PLY type name written for it (64-bit integers use the common `int64`/`uint64`
    /// extension).
    pub fn ply_name(self) -> &'static str {
        match self {
            Self::I8 => "char",
            Self::U8 => "uchar",
            Self::I16 => "short",
            Self::U16 => "ushort",
            Self::I32 => "int",
            Self::U32 => "uint",
            Self::I64 => "int64",
            Self::U64 => "uint64",
            Self::F32 => "float",
            Self::F64 => "double",
        }
    }

    /// From a PCD TYPE letter and SIZE.
    pub fn from_pcd(kind: u8, size: usize) -> Option<Self> {
        Some(match (kind, size) {
            (b'F', 4) => Self::F32,
            (b'F', 8) => Self::F64,
            (b'I', 1) => Self::I8,
            (b'I', 2) => Self::I16,
            (b'I', 4) => Self::I32,
            (b'I', 8) => Self::I64,
            (b'U', 1) => Self::U8,
            (b'U', 2) => Self::U16,
            (b'U', 4) => Self::U32,
            (b'U', 8) => Self::U64,
            _ => return None,
        })
    }

    /// Decodes one little-endian value (`b` holds at least `size()` bytes) as f64.
    #[allow(clippy::cast_precision_loss, reason = "64-bit integers read as f64")]
    #[inline]
    pub fn decode(self, b: &[u8]) -> f64 {
        match self {
            Self::I8 => f64::from(b[0] as i8),
            Self::U8 => f64::from(b[0]),
            Self::I16 => f64::from(i16::from_le_bytes([b[0], b[1]])),
            Self::U16 => f64::from(u16::from_le_bytes([b[0], b[1]])),
            Self::I32 => f64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::U32 => f64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::F32 => f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]])),
            Self::I64 => i64::from_le_bytes(b[..8].try_into().unwrap_or_default()) as f64,
            Self::U64 => u64::from_le_bytes(b[..8].try_into().unwrap_or_default()) as f64,
            Self::F64 => f64::from_le_bytes(b[..8].try_into().unwrap_or_default()),
        }
    }
}

impl fmt::Display for ScalarType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.ply_name())
    }
}

/// One named per-point attribute.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Its name in the file (`red`, `intensity`, `rgba`, ...).
    pub name: String,
    /// The type the file declared.
    pub ty: ScalarType,
    /// `len * ty.size()` bytes, little endian.
    pub data: Vec<u8>,
}

impl Column {
    /// An empty column with room for `n` values.
    pub fn with_capacity(name: &str, ty: ScalarType, n: usize) -> Self {
        Self {
            name: name.to_owned(),
            ty,
            data: Vec::with_capacity(n * ty.size()),
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.data.len() / self.ty.size()
    }

    /// True when the column holds no value.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The bytes of value `i`.
    pub fn bytes(&self, i: usize) -> &[u8] {
        let s = self.ty.size();
        &self.data[i * s..(i + 1) * s]
    }

    /// Value `i` as f64.
    pub fn get(&self, i: usize) -> f64 {
        self.ty.decode(self.bytes(i))
    }

    /// Every value as f32.
    #[allow(clippy::cast_possible_truncation, reason = "signals are f32")]
    pub fn to_f32(&self) -> Vec<f32> {
        self.data
            .chunks_exact(self.ty.size())
            .map(|b| self.ty.decode(b) as f32)
            .collect()
    }

    /// Value `i` as the raw 32 bits (packed colours: PCD `rgb` F4 or `rgba` U4).
    pub fn bits32(&self, i: usize) -> u32 {
        let b = self.bytes(i);
        u32::from_le_bytes([b[0], b[1], b[2], b[3]])
    }

    /// Keeps the values at `keep` (in that order).
    pub fn select(&self, keep: &[u32]) -> Self {
        let s = self.ty.size();
        let mut data = Vec::with_capacity(keep.len() * s);
        for &i in keep {
            data.extend_from_slice(self.bytes(i as usize));
        }
        Self {
            name: self.name.clone(),
            ty: self.ty,
            data,
        }
    }
}

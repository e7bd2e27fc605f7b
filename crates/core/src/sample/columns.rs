//! The columns a sample adds to a written file (score, design weight, multiplicity, index,
//! rank), for the writers of [`crate::io`].

use super::{Design, Sample};
use crate::io::{Column, ScalarType};

impl Sample {
    /// The columns this sample adds, one value per chosen point: `score` (f32, from
    /// `scores`, every point's), `weight` (f32, the design weight of [`super::design`]:
    /// 1/(M π_i) per draw for iid and systematic, 1/(inclusion probability) for distinct and
    /// uniform; not written for `top` or a scoring of every point, which have none),
    /// `multiplicity` (u32, draws of the point for iid) and `index` (u32, the point's row in
    /// the input as read).
    pub fn columns(&self, scores: &[f32]) -> Vec<Column> {
        let m = self.indices.len();
        let weighted = self.design != Design::None;
        let mut score = Column::with_capacity("score", ScalarType::F32, m);
        let mut weight = Column::with_capacity("weight", ScalarType::F32, if weighted { m } else { 0 });
        let mut mult = Column::with_capacity("multiplicity", ScalarType::U32, m);
        let mut index = Column::with_capacity("index", ScalarType::U32, m);
        for (k, &i) in self.indices.iter().enumerate() {
            score.data.extend_from_slice(&scores[i as usize].to_le_bytes());
            if weighted {
                weight.data.extend_from_slice(&self.weight[k].to_le_bytes());
            }
            mult.data.extend_from_slice(&self.multiplicity[k].to_le_bytes());
            index.data.extend_from_slice(&i.to_le_bytes());
        }
        if weighted {
            vec![score, weight, mult, index]
        } else {
            vec![score, mult, index]
        }
    }
}

/// The `rank` column (u32, 0, 1, 2, ...) of a progressive sample (distinct, top, uniform):
/// its points in rank order, so every prefix of ranks is itself a sample.
pub fn rank_column(m: usize) -> Column {
    let mut rank = Column::with_capacity("rank", ScalarType::U32, m);
    for k in 0..m {
        let k = u32::try_from(k).expect("point indices are u32");
        rank.data.extend_from_slice(&k.to_le_bytes());
    }
    rank
}

//! What `resample` and `score` print: one value, written as JSON (`--json`) or as one line.

use crate::args::OutputFormat;
use serde::Serialize;

/// One file written.
#[derive(Serialize)]
pub(super) struct Written {
    pub(super) file: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) ratio: Option<f64>,
    pub(super) points: usize,
}

/// One attribute signal as used.
#[derive(Serialize)]
pub(super) struct AttributeSummary {
    pub(super) name: String,
    pub(super) weight: f32,
    pub(super) channels: usize,
}

/// Seconds per stage.
#[derive(Serialize)]
pub(super) struct Seconds {
    pub(super) read: f64,
    pub(super) graph: f64,
    pub(super) filter: f64,
    pub(super) sample: f64,
    pub(super) write: f64,
}

/// What `resample` and `score` did: printed as JSON (`--json`) or as one line.
#[derive(Serialize)]
pub(super) struct Summary {
    pub(super) command: &'static str,
    pub(super) input: String,
    pub(super) output: String,
    pub(super) format: OutputFormat,
    pub(super) outputs: Vec<Written>,
    pub(super) points_in: usize,
    pub(super) points_out: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) draws: Option<usize>,
    pub(super) skipped_non_finite: usize,
    /// The graph used (`auto` resolved to its k)...
    pub(super) graph: String,
    /// ...and as asked (`auto`, or the same as `graph`).
    pub(super) graph_rule: String,
    pub(super) sigma_rule: String,
    pub(super) sigma: f32,
    pub(super) filter: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) sampler: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) uniform_floor: Option<f32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) seed: Option<u64>,
    pub(super) c: f32,
    pub(super) attributes: Vec<AttributeSummary>,
    pub(super) device: String,
    pub(super) seconds: Seconds,
}

impl Summary {
    pub(super) fn print(&self, json_out: bool, quiet: bool) {
        if json_out {
            println!("{}", serde_json::to_string(self).unwrap_or_default());
        } else if !quiet {
            let files: Vec<&str> = self.outputs.iter().map(|o| o.file.as_str()).collect();
            let sampled = match (&self.sampler, self.seed) {
                (Some(kind), Some(seed)) => format!("{} out, sampler {kind}, seed {seed}", self.points_out),
                _ => format!("{} scored", self.points_out),
            };
            let s = &self.seconds;
            let chosen = if self.graph_rule == self.graph {
                ""
            } else {
                ", chosen by auto"
            };
            println!(
                "{} in, {sampled}, graph {}{chosen} (sigma {}), filter {}, device {}; read {:.2} s, graph {:.2} s, filter {:.2} s, sample {:.2} s, write {:.2} s -> {}",
                self.points_in,
                self.graph,
                self.sigma,
                self.filter,
                self.device,
                s.read,
                s.graph,
                s.filter,
                s.sample,
                s.write,
                files.join(", ")
            );
        }
    }
}

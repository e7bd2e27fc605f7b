//! The plan as JSON: what a worker reads, checked on the way in (the tiles cover the grid's
//! codes once, in order, and their counts add up).

use super::plan::{supports, Plan, ReadSpec, TileSpec};
use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::graph::cpu::grid_hash::level_shift;
use crate::graph::{GraphConfig, GraphKind, Sigma};
use crate::io::select::Bounds;
use crate::pipeline::Config;
use crate::sample::SamplerKind;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

impl Plan {
    /// The plan as JSON (the format [`Plan::from_json`] reads).
    pub fn to_json(&self) -> String {
        let c = &self.config;
        let v = json!({
            "pcresample_plan": 1,
            "input": self.input.to_string_lossy(),
            "more_inputs": self.more_inputs.iter().map(|p| p.to_string_lossy()).collect::<Vec<_>>(),
            "read": {
                "strict": self.read.strict,
                "columns": self.read.columns,
                "bounds": self.read.bounds.map(|b| [b.min, b.max].concat()),
                "max_depth": self.read.max_depth,
            },
            "graph": c.graph.kind.to_string(),
            "sigma": c.graph.sigma.to_string(),
            "filter": c.filter.to_string(),
            "sampler": c.sampler.to_string(),
            "count": self.count,
            "seed": c.seed,
            "uniform_floor": c.uniform_floor,
            "points": self.points,
            "origin": self.origin,
            "lo": self.lo,
            "hi": self.hi,
            "level": self.level,
            "halo": self.halo,
            "buckets": self.buckets.as_ref().map(|b| b.to_string_lossy()),
            "tiles": self.tiles.iter().map(|t| json!({
                "codes": t.codes, "points": t.points, "first": t.first
            })).collect::<Vec<_>>(),
        });
        serde_json::to_string_pretty(&v).expect("a JSON value prints")
    }

    /// Reads a plan written by [`Plan::to_json`]; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<Self> {
        let bad = |why: String| crate::io::bad(path, format!("not a pcresample tile plan: {why}"));
        let v: Value = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        if v["pcresample_plan"] != json!(1) {
            return Err(bad("no `pcresample_plan: 1` field".into()));
        }
        let field = |name: &str| -> Result<&Value> { v.get(name).ok_or_else(|| bad(format!("no `{name}` field"))) };
        let text_of = |name: &str| -> Result<String> {
            field(name)?
                .as_str()
                .map(str::to_owned)
                .ok_or_else(|| bad(format!("`{name}` is not a string")))
        };
        let parse = |name: &str, e: String| bad(format!("`{name}`: {e}"));
        let u64_of = |x: &Value, name: &str| x.as_u64().ok_or_else(|| bad(format!("`{name}` is not a count")));
        let f64_of = |x: &Value, name: &str| x.as_f64().ok_or_else(|| bad(format!("`{name}` is not a number")));
        let three = |name: &str| -> Result<[f64; 3]> {
            let a = field(name)?.as_array().filter(|a| a.len() == 3);
            let a = a.ok_or_else(|| bad(format!("`{name}` is not three numbers")))?;
            Ok([f64_of(&a[0], name)?, f64_of(&a[1], name)?, f64_of(&a[2], name)?])
        };
        #[allow(clippy::cast_possible_truncation, reason = "written from f32")]
        let three32 = |name: &str| three(name).map(|a| a.map(|x| x as f32));
        // A field's parse error, under the field's name.
        let in_field = |name: &'static str| move |e: Error| parse(name, e.to_string());
        let graph: GraphKind = text_of("graph")?.parse().map_err(in_field("graph"))?;
        let sigma: Sigma = text_of("sigma")?.parse().map_err(in_field("sigma"))?;
        let filter: Filter = text_of("filter")?.parse().map_err(in_field("filter"))?;
        let sampler: SamplerKind = text_of("sampler")?.parse().map_err(in_field("sampler"))?;
        let count = usize::try_from(u64_of(field("count")?, "count")?).map_err(|e| parse("count", e.to_string()))?;
        #[allow(clippy::cast_possible_truncation, reason = "written from f32")]
        let floor = f64_of(field("uniform_floor")?, "uniform_floor")? as f32;
        let config = Config {
            graph: GraphConfig { kind: graph, sigma },
            ..Config::default()
        }
        .filter(filter)
        .sampler(sampler)
        .uniform_floor(floor)
        .count(count)
        .seed(u64_of(field("seed")?, "seed")?);
        let read = &v["read"];
        let bounds = match read["bounds"].as_array() {
            Some(b) if b.len() == 6 => {
                let x: Vec<f64> = b.iter().map(|x| f64_of(x, "bounds")).collect::<Result<_>>()?;
                Some(Bounds {
                    min: [x[0], x[1], x[2]],
                    max: [x[3], x[4], x[5]],
                })
            }
            _ => None,
        };
        let columns = read["columns"]
            .as_array()
            .map(|c| c.iter().filter_map(|s| s.as_str().map(str::to_owned)).collect());
        let tiles = field("tiles")?
            .as_array()
            .ok_or_else(|| bad("`tiles` is not a list".into()))?
            .iter()
            .map(|t| {
                let codes = t["codes"].as_array().filter(|c| c.len() == 2);
                let codes = codes.ok_or_else(|| bad("a tile's `codes` is not two codes".into()))?;
                let code = |x: &Value| u32::try_from(u64_of(x, "codes")?).map_err(|e| parse("codes", e.to_string()));
                Ok(TileSpec {
                    codes: [code(&codes[0])?, code(&codes[1])?],
                    points: u64_of(&t["points"], "points")?,
                    first: u64_of(&t["first"], "first")?,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        #[allow(clippy::cast_possible_truncation, reason = "written from f32")]
        let halo = f64_of(field("halo")?, "halo")? as f32;
        let plan = Self {
            input: PathBuf::from(text_of("input")?),
            more_inputs: v["more_inputs"]
                .as_array()
                .map(|a| a.iter().filter_map(|s| s.as_str().map(PathBuf::from)).collect())
                .unwrap_or_default(),
            read: ReadSpec {
                strict: read["strict"].as_bool().unwrap_or(false),
                columns,
                bounds,
                max_depth: read["max_depth"].as_u64().and_then(|d| u32::try_from(d).ok()),
            },
            config,
            count,
            points: u64_of(field("points")?, "points")?,
            origin: three("origin")?,
            lo: three32("lo")?,
            hi: three32("hi")?,
            level: u32::try_from(u64_of(field("level")?, "level")?).map_err(|e| parse("level", e.to_string()))?,
            halo,
            tiles,
            buckets: v["buckets"].as_str().map(PathBuf::from),
        };
        plan.check().map_err(bad)?;
        Ok(plan)
    }

    /// The tiles cover the grid's codes once, in order, and their counts add up.
    fn check(&self) -> std::result::Result<(), String> {
        if !supports(&self.config) {
            return Err(format!(
                "{} on {} does not run tiled",
                self.config.filter, self.config.graph.kind
            ));
        }
        let GraphKind::Knn { k } = self.config.graph.kind else {
            unreachable!("supports() checked the kNN graph")
        };
        if self.points <= u64::from(k) {
            return Err(format!("{} points, not more than k = {k}", self.points));
        }
        let layout = self.layout();
        if self.level > layout.max_level() {
            return Err(format!(
                "level {} is past the grid's {}",
                self.level,
                layout.max_level()
            ));
        }
        let cells = 1u64 << (layout.total_bits() - level_shift(self.level, layout.bits));
        let (mut next, mut first) = (0u64, 0u64);
        for (i, t) in self.tiles.iter().enumerate() {
            if u64::from(t.codes[0]) != next || t.codes[1] <= t.codes[0] || t.first != first {
                return Err(format!("tile {i} does not follow tile {}", i.saturating_sub(1)));
            }
            next = u64::from(t.codes[1]);
            first += t.points;
        }
        if next != cells || first != self.points {
            return Err(format!(
                "the tiles cover {next} of {cells} cells and {first} of {} points",
                self.points
            ));
        }
        Ok(())
    }
}

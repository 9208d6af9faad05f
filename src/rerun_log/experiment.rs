//! The paper's experiments into one recording (`iom-viz experiment --rrd FILE`): one
//! lane per run, named by the run's file stem (`fig9_config2_iom`), grouped by session
//! (`fig6`, `fig7`, `fig9_config1`, ...: the lanes that ran side by side on one master
//! input), on `stamp` = `sim_time` = the script's t.

use std::collections::HashMap;

use super::{EventLevel, LaneSpec, RerunLogError, RerunSink};
use crate::experiment::{Experiment, Run};
use crate::robot::Configuration;

/// The session a run belongs to: the experiment, and the Fig. 8 configuration for fig9.
pub fn group_of(experiment: Experiment, configuration: Option<Configuration>) -> String {
    match configuration {
        Some(c) => format!("{experiment}_config{}", c.number()),
        None => experiment.name().to_string(),
    }
}

/// The lanes [`crate::experiment::run`] produces for these experiments, in its order.
pub fn lanes(experiments: &[Experiment]) -> Vec<LaneSpec> {
    let mut out = Vec::new();
    for &e in experiments {
        let configurations: Vec<Option<Configuration>> = match e {
            Experiment::Fig6 | Experiment::Fig7 => vec![None],
            Experiment::Fig9 => Configuration::ALL.into_iter().map(Some).collect(),
        };
        for c in configurations {
            for &method in e.methods() {
                let run = Run {
                    experiment: e,
                    configuration: c,
                    method,
                    records: Vec::new(),
                };
                out.push(LaneSpec {
                    name: run.stem(),
                    method,
                    group: Some(group_of(e, c)),
                });
            }
        }
    }
    out
}

/// A sample time in seconds as the sink's nanosecond stamp.
pub fn stamp_ns(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// Log runs into `sink` (whose lanes are [`lanes`] of their experiments): every record,
/// and a clutch entry on `events` where each session starts (the first sample clutches,
/// eq 30). A run without a lane of its stem is an error, not skipped.
pub fn log_runs(sink: &mut RerunSink, runs: &[Run]) -> Result<(), RerunLogError> {
    let index: HashMap<String, usize> = sink
        .lanes()
        .enumerate()
        .map(|(i, l)| (l.name.clone(), i))
        .collect();
    let mut clutched: Vec<String> = Vec::new();
    for run in runs {
        let stem = run.stem();
        let Some(&lane) = index.get(&stem) else {
            return Err(RerunLogError::BadLaneName(stem));
        };
        let group = group_of(run.experiment, run.configuration);
        if let Some(first) = run.records.first()
            && !clutched.contains(&group)
        {
            sink.log_event(
                stamp_ns(first.t),
                &format!("{group}: clutch, the offsets of eq 30 captured"),
                EventLevel::Info,
            )?;
            clutched.push(group);
        }
        for r in &run.records {
            sink.log_step(lane, stamp_ns(r.t), r)?;
        }
    }
    sink.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_the_runs_of_the_experiments() {
        let es = Experiment::ALL;
        let specs = lanes(&es);
        let mut runs = Vec::new();
        for e in es {
            runs.extend(crate::experiment::run(e, Some(2)).unwrap());
        }
        assert_eq!(specs.len(), runs.len());
        for (s, r) in specs.iter().zip(&runs) {
            assert_eq!(s.name, r.stem());
            assert_eq!(s.method, r.method);
        }
        assert_eq!(specs[0].group.as_deref(), Some("fig6"));
        assert_eq!(specs.last().unwrap().group.as_deref(), Some("fig9_config3"));
        assert_eq!(stamp_ns(0.001), 1_000_000);
    }
}

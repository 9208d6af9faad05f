//! `iom-viz experiment <fig6|fig7|fig9|all> --out DIR`: the paper's Section VI runs,
//! headless. Writes per run `DIR/<stem>.csv`, the figures `DIR/<fig>.png` and `.svg`,
//! `DIR/summary.json` and `DIR/summary.md`; with `--rrd FILE` (feature `rerun`) also one
//! Rerun recording of every run (`rerun_log::experiment`: one lane per run).

use std::fs;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::experiment::{self, Experiment, figures};

/// Arguments of `iom-viz experiment`.
#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {
    /// fig6, fig7, fig9 or all.
    pub which: String,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Run only the first N steps of each script (quick checks); default: the whole script.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// Also write every run into this Rerun recording (.rrd), one lane per run.
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Rate of the recording's 3D entities, Hz, on the sim_time grid; 0 draws every step.
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    #[arg(long, default_value_t = crate::rerun_log::DEFAULT_SPATIAL_HZ, requires = "rrd")]
    pub rrd_hz: f64,
}

#[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
fn open_rrd(
    args: &ExperimentArgs,
    which: &[Experiment],
) -> anyhow::Result<Option<crate::rerun_log::RerunSink>> {
    use crate::rerun_log::{self, RerunSink, SinkOptions};
    let Some(path) = &args.rrd else {
        return Ok(None);
    };
    let hz = args.rrd_hz;
    if !(hz.is_finite() && hz >= 0.0) {
        anyhow::bail!("--rrd-hz must be a finite rate >= 0 (0: every step), not {hz}");
    }
    let opts = SinkOptions {
        spatial_hz: (hz > 0.0).then_some(hz),
        ..SinkOptions::buffered()
    };
    let sink = RerunSink::save(path, rerun_log::experiment::lanes(which), opts)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Some(sink))
}

fn parse_which(name: &str) -> anyhow::Result<Vec<Experiment>> {
    if name == "all" {
        return Ok(Experiment::ALL.to_vec());
    }
    Ok(vec![
        name.parse::<Experiment>()
            .map_err(|e| anyhow::anyhow!("{e} (or all)"))?,
    ])
}

/// Run `iom-viz experiment`.
pub fn run_experiment(args: &ExperimentArgs) -> anyhow::Result<ExitCode> {
    let which = parse_which(&args.which)?;
    fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    let mut rrd = open_rrd(args, &which)?;
    let mut rows = Vec::new();
    for e in which {
        let runs = experiment::run(e, args.max_steps)?;
        #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
        if let Some(sink) = rrd.as_mut() {
            crate::rerun_log::experiment::log_runs(sink, &runs)
                .context("cannot log the runs to the Rerun recording")?;
        }
        for r in &runs {
            let path = args.out.join(format!("{}.csv", r.stem()));
            fs::write(&path, experiment::csv(r))
                .with_context(|| format!("cannot write {}", path.display()))?;
            rows.push(experiment::summarise(r));
        }
        for (stem, fig) in figures::figures(e, &runs) {
            for (ext, f) in [
                (
                    "png",
                    figures::write_png as fn(&_, &_) -> Result<(), String>,
                ),
                ("svg", figures::write_svg),
            ] {
                let path = args.out.join(format!("{stem}.{ext}"));
                f(&path, &fig)
                    .map_err(|err| anyhow::anyhow!("cannot draw {}: {err}", path.display()))?;
            }
        }
    }
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    if let Some(sink) = rrd {
        sink.finish().context("cannot finish the Rerun recording")?;
    }
    let json = args.out.join("summary.json");
    fs::write(&json, experiment::summary_json(&rows))
        .with_context(|| format!("cannot write {}", json.display()))?;
    let md = args.out.join("summary.md");
    fs::write(&md, experiment::summary_md(&rows))
        .with_context(|| format!("cannot write {}", md.display()))?;
    print!("{}", experiment::summary_md(&rows));
    Ok(ExitCode::SUCCESS)
}

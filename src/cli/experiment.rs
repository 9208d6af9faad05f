//! `iom-viz experiment <fig6|fig7|fig9|all> --out DIR`: the paper's Section VI runs,
//! headless. Writes per run `DIR/<stem>.csv`, the figures `DIR/<fig>.png` and `.svg`,
//! `DIR/summary.json` and `DIR/summary.md`.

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
    let mut rows = Vec::new();
    for e in which {
        let runs = experiment::run(e, args.max_steps)?;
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
    let json = args.out.join("summary.json");
    fs::write(&json, experiment::summary_json(&rows))
        .with_context(|| format!("cannot write {}", json.display()))?;
    let md = args.out.join("summary.md");
    fs::write(&md, experiment::summary_md(&rows))
        .with_context(|| format!("cannot write {}", md.display()))?;
    print!("{}", experiment::summary_md(&rows));
    Ok(ExitCode::SUCCESS)
}

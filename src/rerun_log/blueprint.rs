//! The viewer layout sent with every recording: per session (lane group), the robot view
//! with all its lanes' arms, one ball view per lane, the event log, and the plot rows of
//! Figs. 6, 7 and 9 side by side, one column per lane. Several sessions become tabs.

use rerun::blueprint::{
    Blueprint, ContainerLike, Horizontal, Spatial3DView, Tabs, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};

use super::{LaneSpec, Plot, lane_path, lane_root};

/// The rows of a lane's plot column, top to bottom: title and the plots drawn in it.
pub const PLOT_ROWS: [(&str, &[Plot]); 5] = [
    ("log(R_mᵀR_s) (Fig. 6)", &[Plot::EMasterSlave]),
    (
        "log(R_mᵀR_sd) with κ̄ (eq 31; Figs. 7, 9)",
        &[Plot::KappaBar, Plot::EBias],
    ),
    ("log(R_sᵀR_sd)", &[Plot::ETrack]),
    ("θ_min, margin", &[Plot::ThetaMin, Plot::DegenerateMargin]),
    (
        "‖log(R_sᵀR_sd)‖, ∠(log(R_mᵀR_sd), ±κ)",
        &[Plot::TrackingError, Plot::KappaMisalignment],
    ),
];

/// The groups of `lanes` in order of first appearance, each with its lanes.
pub fn groups(lanes: &[LaneSpec]) -> Vec<(Option<&str>, Vec<&LaneSpec>)> {
    let mut out: Vec<(Option<&str>, Vec<&LaneSpec>)> = Vec::new();
    for l in lanes {
        let g = l.group.as_deref();
        match out.iter_mut().find(|(k, _)| *k == g) {
            Some((_, v)) => v.push(l),
            None => out.push((g, vec![l])),
        }
    }
    out
}

fn plot_column(lane: &LaneSpec) -> ContainerLike {
    let rows = PLOT_ROWS.iter().map(|(title, plots)| {
        TimeSeriesView::new(format!("{}: {title}", lane.name))
            .with_contents(
                plots
                    .iter()
                    .map(|p| format!("+ {}", lane_path("plots", &lane.name, p.name()))),
            )
            .into()
    });
    Vertical::new(rows).with_name(lane.name.clone()).into()
}

fn session(name: Option<&str>, lanes: &[&LaneSpec]) -> ContainerLike {
    let title = name.unwrap_or("session");
    let robot = Spatial3DView::new(format!("robot ({title})"))
        .with_origin("world")
        .with_contents(
            lanes
                .iter()
                .map(|l| format!("+ {}/**", lane_root("world", &l.name))),
        );
    let balls = Tabs::new(lanes.iter().map(|l| {
        Spatial3DView::new(format!("ball {}", l.name))
            .with_origin("ball")
            .with_contents([
                "+ /ball/boundary".to_string(),
                format!("+ {}/**", lane_root("ball", &l.name)),
            ])
            .into()
    }));
    let events = TextLogView::new("events")
        .with_origin("events")
        .with_contents(["+ $origin/**"]);
    let left = Vertical::new([robot.into(), balls.into(), events.into()])
        .with_row_shares([0.45, 0.4, 0.15]);
    let plots = Horizontal::new(lanes.iter().map(|l| plot_column(l)));
    let n = lanes.len() as f32;
    Horizontal::new([left.into(), plots.into()])
        .with_name(title.to_string())
        .with_column_shares([1.0, n.max(1.0)])
        .into()
}

/// The layout for these lanes, on the `sim_time` timeline.
pub fn blueprint(lanes: &[LaneSpec]) -> Blueprint {
    let gs = groups(lanes);
    let root: ContainerLike = if gs.len() == 1 {
        session(gs[0].0, &gs[0].1)
    } else {
        Tabs::new(gs.iter().map(|(g, ls)| session(*g, ls))).into()
    };
    Blueprint::new(root)
        .with_auto_views(false)
        .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{EpdmAxis, Method};

    #[test]
    fn groups_keep_first_appearance_order() {
        let l = |n: &str, g: Option<&str>| LaneSpec {
            name: n.into(),
            method: Method::Iom,
            group: g.map(str::to_string),
        };
        let lanes = [
            l("a", Some("x")),
            l("b", Some("y")),
            l("c", Some("x")),
            l("d", None),
        ];
        let g = groups(&lanes);
        let names: Vec<(Option<&str>, Vec<&str>)> = g
            .iter()
            .map(|(k, v)| (*k, v.iter().map(|l| l.name.as_str()).collect()))
            .collect();
        assert_eq!(
            names,
            vec![
                (Some("x"), vec!["a", "c"]),
                (Some("y"), vec!["b"]),
                (None, vec!["d"])
            ]
        );
        // Every plot appears in exactly one row of a lane's column.
        for p in Plot::ALL {
            let n = PLOT_ROWS.iter().filter(|(_, ps)| ps.contains(&p)).count();
            assert_eq!(n, 1, "{p:?}");
        }
        let _ = blueprint(&LaneSpec::of_methods(&[
            Method::Dmm,
            Method::Epdm(EpdmAxis::X),
        ]));
    }
}

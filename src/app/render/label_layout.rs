//! Where the 3D views put their labels: every label inside the view, no two overlapping,
//! off the markers and thick curves they annotate where there is room, and a leader line
//! back to the anchor whenever a label had to move farther away than it asked.
//!
//! [`layout`] is pure (screen points in, rects out) so that it can be tested on its own
//! and on the scenes the app draws. It works in four deterministic steps:
//!
//! 1. **Candidates.** Each label in turn (input order is priority order) tries its
//!    requested spot, the spots mirrored about its anchor, centred above and below, and
//!    the same pushed outwards; each is clamped into the view. The cheapest wins: overlap
//!    with labels placed before weighs most, then overlap with obstacles, then how far
//!    the clamp moved the spot, then its distance from the requested one.
//! 2. **Push-apart.** Labels that still overlap are pushed apart along the axis of least
//!    penetration, half each, and clamped back into the view, for a bounded number of
//!    rounds.
//! 3. **Resolve.** Labels are accepted in order; one that still overlaps an accepted one
//!    takes the free spot nearest its requested one on a grid over the view.
//! 4. **Stack.** If some label found no spot, all labels are stacked in shelves
//!    (next-fit decreasing height) when that fits them all; otherwise the labels without a
//!    spot are dropped and said so ([`Placement::Dropped`]). Shelf packing fits whenever
//!    `2·A/W + h_max ≤ H` (A the labels' total area, W × H the view less its margin, h_max
//!    the tallest label: the next-fit decreasing height bound of Coffman, Garey, Johnson
//!    and Tarjan, 1980), so no label is dropped in a view with that much room.

use eframe::egui::{Pos2, Rect, Vec2, pos2, vec2};

/// One label to place, in screen points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabelBox {
    /// The screen point the label annotates.
    pub anchor: Pos2,
    /// The label's size (text plus its padding).
    pub size: Vec2,
    /// Where the label's bottom-left corner wants to be, relative to the anchor.
    pub offset: Vec2,
}

impl LabelBox {
    /// The rect the label asks for.
    pub fn nominal(&self) -> Rect {
        Rect::from_min_size(
            self.anchor + vec2(self.offset.x, self.offset.y - self.size.y),
            self.size,
        )
    }
}

/// The knobs of [`layout`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Distance every label keeps from the view's edges.
    pub margin: f32,
    /// Distance every label keeps from every other label.
    pub gap: f32,
    /// Rounds of push-apart (step 2).
    pub push_rounds: usize,
    /// How much farther from its anchor than requested a label may sit before it gets a
    /// leader line.
    pub leader_slack: f32,
    /// Step of the grid that step 3 searches.
    pub grid_step: f32,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            margin: 4.0,
            gap: 2.0,
            push_rounds: 24,
            leader_slack: 2.0,
            grid_step: 4.0,
        }
    }
}

/// Why a label is not shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// Its anchor, size or offset is not finite, or its size is negative.
    NotFinite,
    /// Its anchor is outside the view (off screen or clipped away).
    AnchorOutside,
    /// It is larger than the view less its margin (or the view itself is not usable).
    TooLarge,
    /// Every free spot was taken and the labels do not stack into the view.
    NoRoom,
}

/// Where one label went.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// Shown at `rect`; `leader` runs from the anchor to the nearest point of `rect` when
    /// the label sits farther from its anchor than it asked for.
    Placed {
        /// The label's rect, inside the view less its margin.
        rect: Rect,
        /// The leader line, anchor first.
        leader: Option<[Pos2; 2]>,
    },
    /// Not shown.
    Dropped(DropReason),
}

impl Placement {
    /// The rect, if shown.
    pub fn rect(&self) -> Option<Rect> {
        match self {
            Placement::Placed { rect, .. } => Some(*rect),
            Placement::Dropped(_) => None,
        }
    }

    /// The leader line, if shown with one.
    pub fn leader(&self) -> Option<[Pos2; 2]> {
        match self {
            Placement::Placed { leader, .. } => *leader,
            Placement::Dropped(_) => None,
        }
    }
}

/// The result of [`layout`]: one placement per input label, in input order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Layout {
    /// One per label.
    pub placements: Vec<Placement>,
    /// True when step 4 stacked the labels in shelves.
    pub stacked: bool,
}

impl Layout {
    /// The shown labels' rects with their input index.
    pub fn rects(&self) -> impl Iterator<Item = (usize, Rect)> + '_ {
        self.placements
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.rect().map(|r| (i, r)))
    }

    /// How many labels were dropped.
    pub fn dropped(&self) -> usize {
        self.placements
            .iter()
            .filter(|p| matches!(p, Placement::Dropped(_)))
            .count()
    }
}

/// The area two rects share (0 when they only touch or are apart).
pub fn overlap_area(a: &Rect, b: &Rect) -> f32 {
    let w = a.max.x.min(b.max.x) - a.min.x.max(b.min.x);
    let h = a.max.y.min(b.max.y) - a.min.y.max(b.min.y);
    if w > 0.0 && h > 0.0 { w * h } else { 0.0 }
}

/// Distance from `p` to the nearest point of `r` (0 inside).
fn distance_to(r: &Rect, p: Pos2) -> f32 {
    (r.clamp(p) - p).length()
}

/// `r` moved (not resized) to lie inside `bounds`; `r` must fit in `bounds`.
fn clamp_into(r: Rect, bounds: &Rect) -> Rect {
    let x = r.min.x.clamp(bounds.min.x, bounds.max.x - r.width());
    let y = r.min.y.clamp(bounds.min.y, bounds.max.y - r.height());
    Rect::from_min_size(pos2(x, y), r.size())
}

fn too_close(a: &Rect, b: &Rect, gap: f32) -> bool {
    overlap_area(&a.expand(0.5 * gap), &b.expand(0.5 * gap)) > 0.0
}

/// Place `labels` inside `view` (less `params.margin`), avoiding each other (always) and
/// `obstacles` (where there is room). See the module docs for the steps and the
/// guarantee; the result is a function of the inputs only.
pub fn layout(labels: &[LabelBox], obstacles: &[Rect], view: Rect, params: &Params) -> Layout {
    let inner = view.shrink(params.margin.max(0.0));
    let gap = if params.gap.is_finite() {
        params.gap.max(0.0)
    } else {
        0.0
    };
    let usable = inner.is_finite() && inner.width() > 0.0 && inner.height() > 0.0;
    let obstacles: Vec<Rect> = obstacles.iter().copied().filter(Rect::is_finite).collect();
    let check = |l: &LabelBox| -> Result<(), DropReason> {
        let finite = l.anchor.is_finite() && l.size.is_finite() && l.offset.is_finite();
        if !finite || l.size.x < 0.0 || l.size.y < 0.0 {
            Err(DropReason::NotFinite)
        } else if !usable || l.size.x > inner.width() || l.size.y > inner.height() {
            Err(DropReason::TooLarge)
        } else if !view.contains(l.anchor) {
            Err(DropReason::AnchorOutside)
        } else {
            Ok(())
        }
    };
    let status: Vec<Result<(), DropReason>> = labels.iter().map(check).collect();
    let live: Vec<usize> = (0..labels.len()).filter(|&i| status[i].is_ok()).collect();

    // Step 1: candidates.
    let mut rects: Vec<Rect> = vec![Rect::NOTHING; labels.len()];
    let mut placed: Vec<Rect> = Vec::with_capacity(live.len());
    for &i in &live {
        let l = &labels[i];
        let nominal = l.nominal();
        // Only the obstacles some candidate can touch (views hand over many stroke
        // samples; each label reaches few of them).
        let reach = candidates(l, gap)
            .map(|c| clamp_into(c, &inner))
            .fold(Rect::NOTHING, |a, c| a.union(c));
        let near: Vec<Rect> = obstacles
            .iter()
            .filter(|o| overlap_area(o, &reach) > 0.0)
            .copied()
            .collect();
        let best = candidates(l, gap)
            .map(|spot| {
                let c = clamp_into(spot, &inner);
                let crowd: f32 = placed
                    .iter()
                    .map(|p| overlap_area(&c, &p.expand(gap)))
                    .sum();
                let hidden: f32 = near.iter().map(|o| overlap_area(&c, o)).sum();
                // Another spot around the anchor is cheap; being pushed in from the
                // edge (onto the anchor, off the side it was meant for) is not.
                let moved =
                    0.25 * (spot.min - nominal.min).length() + 2.0 * (c.min - spot.min).length();
                (1000.0 * crowd + 10.0 * hidden + moved, c)
            })
            .fold(None, |best: Option<(f32, Rect)>, (cost, c)| match best {
                Some((b, _)) if b <= cost => best,
                _ => Some((cost, c)),
            })
            .map_or(clamp_into(nominal, &inner), |(_, c)| c);
        rects[i] = best;
        placed.push(best);
    }

    // Step 2: push-apart.
    for _ in 0..params.push_rounds {
        let mut any = false;
        for (a, &i) in live.iter().enumerate() {
            for &j in &live[a + 1..] {
                let (ri, rj) = (rects[i].expand(0.5 * gap), rects[j].expand(0.5 * gap));
                if overlap_area(&ri, &rj) <= 0.0 {
                    continue;
                }
                any = true;
                let dx = ri.max.x.min(rj.max.x) - ri.min.x.max(rj.min.x);
                let dy = ri.max.y.min(rj.max.y) - ri.min.y.max(rj.min.y);
                // Ties (the same centre) push the later label right or down.
                let d = rj.center() - ri.center();
                let shift = if dx < dy {
                    vec2(if d.x < 0.0 { -dx } else { dx }, 0.0)
                } else {
                    vec2(0.0, if d.y < 0.0 { -dy } else { dy })
                };
                rects[i] = clamp_into(rects[i].translate(-0.5 * shift), &inner);
                rects[j] = clamp_into(rects[j].translate(0.5 * shift), &inner);
            }
        }
        if !any {
            break;
        }
    }

    // Step 3: resolve in priority order.
    let mut accepted: Vec<Rect> = Vec::with_capacity(live.len());
    let mut homeless = Vec::new();
    for &i in &live {
        let free = |r: &Rect| !accepted.iter().any(|a| too_close(r, a, gap));
        if !free(&rects[i]) {
            match nearest_free(&labels[i], &inner, params.grid_step, &free) {
                Some(r) => rects[i] = r,
                None => {
                    homeless.push(i);
                    continue;
                }
            }
        }
        accepted.push(rects[i]);
    }

    // Step 4: stack, or drop what found no room.
    let mut stacked = false;
    if !homeless.is_empty() {
        let sizes: Vec<Vec2> = live.iter().map(|&i| labels[i].size).collect();
        if let Some(shelved) = shelves(&sizes, &inner, gap) {
            for (&i, r) in live.iter().zip(shelved) {
                rects[i] = r;
            }
            homeless.clear();
            stacked = true;
        }
    }

    let placements = (0..labels.len())
        .map(|i| match status[i] {
            Err(why) => Placement::Dropped(why),
            Ok(()) if homeless.contains(&i) => Placement::Dropped(DropReason::NoRoom),
            Ok(()) => {
                let l = &labels[i];
                let rect = rects[i];
                let asked = distance_to(&l.nominal(), l.anchor);
                let leader = (distance_to(&rect, l.anchor) > asked + params.leader_slack)
                    .then(|| [l.anchor, rect.clamp(l.anchor)]);
                Placement::Placed { rect, leader }
            }
        })
        .collect();
    Layout {
        placements,
        stacked,
    }
}

/// Step 1's spots for `l` (unclamped), the requested one first.
fn candidates(l: &LabelBox, gap: f32) -> impl Iterator<Item = Rect> + '_ {
    let (w, h) = (l.size.x, l.size.y);
    let (dx, dy) = (l.offset.x, l.offset.y);
    // Bottom-left corner offsets: requested, mirrored left, mirrored below, both, centred
    // above and below the anchor.
    let x_right = dx;
    let x_left = -dx - w;
    let x_mid = -0.5 * w;
    let y_req = dy - h;
    let y_mirror = -dy;
    let (y_up, y_down) = if y_req <= y_mirror {
        (y_req, y_mirror)
    } else {
        (y_mirror, y_req)
    };
    let base = [
        (x_right, y_req),
        (x_left, y_req),
        (x_right, y_mirror),
        (x_left, y_mirror),
        (x_mid, y_up),
        (x_mid, y_down),
    ];
    (0..4).flat_map(move |k| {
        let step = k as f32 * (h + gap);
        base.into_iter().map(move |(x, y)| {
            let y = if y <= y_up { y - step } else { y + step };
            Rect::from_min_size(l.anchor + vec2(x, y), l.size)
        })
    })
}

/// The most grid steps along one side of the view that step 3 searches.
const MAX_GRID: usize = 512;

/// The spot on a `step` grid over `inner` nearest to `l`'s requested one that `free`
/// accepts (ties: the first in row-major order).
fn nearest_free(
    l: &LabelBox,
    inner: &Rect,
    step: f32,
    free: &impl Fn(&Rect) -> bool,
) -> Option<Rect> {
    let step = if step.is_finite() && step >= 0.5 {
        step
    } else {
        4.0
    };
    let want = clamp_into(l.nominal(), inner).min;
    // At most MAX_GRID steps a side, whatever the view's size: the search stays bounded.
    let axis = |lo: f32, hi: f32| {
        let step = step.max((hi - lo) / MAX_GRID as f32);
        let n = ((hi - lo) / step).floor().clamp(0.0, MAX_GRID as f32) as usize;
        (0..=n)
            .map(move |k| lo + k as f32 * step)
            .chain(std::iter::once(hi))
    };
    let mut best: Option<(f32, Rect)> = None;
    for y in axis(inner.min.y, inner.max.y - l.size.y) {
        for x in axis(inner.min.x, inner.max.x - l.size.x) {
            let r = Rect::from_min_size(pos2(x, y), l.size);
            let d = (r.min - want).length_sq();
            if best.is_some_and(|(b, _)| b <= d) || !free(&r) {
                continue;
            }
            best = Some((d, r));
        }
    }
    best.map(|(_, r)| r)
}

/// Next-fit decreasing height shelves of `sizes` in `inner`, `gap` apart; `None` when they
/// do not fit. Rects come back in the order of `sizes`.
fn shelves(sizes: &[Vec2], inner: &Rect, gap: f32) -> Option<Vec<Rect>> {
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    // Stable: equal heights keep their priority order.
    order.sort_by(|&a, &b| sizes[b].y.total_cmp(&sizes[a].y));
    let mut out = vec![Rect::NOTHING; sizes.len()];
    let (mut x, mut y, mut shelf_h) = (inner.min.x, inner.min.y, 0.0f32);
    for i in order {
        let s = sizes[i];
        if x + s.x > inner.max.x && x > inner.min.x {
            x = inner.min.x;
            y += shelf_h + gap;
            shelf_h = 0.0;
        }
        if x + s.x > inner.max.x || y + s.y > inner.max.y {
            return None;
        }
        out[i] = Rect::from_min_size(pos2(x, y), s);
        shelf_h = shelf_h.max(s.y);
        x += s.x + gap;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn view() -> Rect {
        Rect::from_min_size(pos2(10.0, 20.0), vec2(400.0, 300.0))
    }

    fn label(x: f32, y: f32, w: f32, h: f32) -> LabelBox {
        LabelBox {
            anchor: pos2(x, y),
            size: vec2(w, h),
            offset: vec2(7.0, -7.0),
        }
    }

    /// Every shown label inside the view less its margin and no two closer than the gap,
    /// checked independently of the layout's own helpers: on a raster of half-point cells
    /// (a rect covers the cells whose centre it contains).
    fn valid_by_raster(layout: &Layout, view: Rect, p: &Params) -> Result<(), String> {
        let inner = view.shrink(p.margin);
        let cells = |r: Rect| {
            let (x0, x1) = (
                (r.min.x * 2.0).round() as i64,
                (r.max.x * 2.0).round() as i64,
            );
            let (y0, y1) = (
                (r.min.y * 2.0).round() as i64,
                (r.max.y * 2.0).round() as i64,
            );
            (x0, x1, y0, y1)
        };
        let mut seen = std::collections::HashMap::new();
        for (i, r) in layout.rects() {
            if r.min.x < inner.min.x - 1e-3
                || r.min.y < inner.min.y - 1e-3
                || r.max.x > inner.max.x + 1e-3
                || r.max.y > inner.max.y + 1e-3
            {
                return Err(format!("label {i} at {r:?} leaves {inner:?}"));
            }
            // Half the gap on each side, so that two rects `gap` apart share no cell.
            let (x0, x1, y0, y1) = cells(r.expand(0.5 * p.gap - 0.26));
            for cx in x0..x1 {
                for cy in y0..y1 {
                    if let Some(j) = seen.insert((cx, cy), i) {
                        return Err(format!("labels {j} and {i} overlap at {cx},{cy}"));
                    }
                }
            }
        }
        Ok(())
    }

    #[test]
    fn the_raster_check_sees_overlaps_and_escapes() {
        let p = Params::default();
        let at = |x: f32, y: f32| Placement::Placed {
            rect: Rect::from_min_size(pos2(x, y), vec2(40.0, 16.0)),
            leader: None,
        };
        let of = |placements| Layout {
            placements,
            stacked: false,
        };
        assert!(valid_by_raster(&of(vec![at(100.0, 100.0), at(142.0, 100.0)]), view(), &p).is_ok());
        assert!(
            valid_by_raster(&of(vec![at(100.0, 100.0), at(139.9, 100.0)]), view(), &p).is_err()
        );
        assert!(
            valid_by_raster(&of(vec![at(100.0, 100.0), at(120.0, 110.0)]), view(), &p).is_err()
        );
        assert!(valid_by_raster(&of(vec![at(12.0, 100.0)]), view(), &p).is_err());
    }

    #[test]
    fn a_huge_crowded_view_stays_bounded() {
        // A 10⁶-point view with a grid step of half a point: the free-spot search is
        // capped, and still finds room.
        let v = Rect::from_min_size(pos2(0.0, 0.0), vec2(1e6, 1e6));
        let p = Params {
            grid_step: 0.5,
            ..Params::default()
        };
        let labels: Vec<_> = (0..40).map(|_| label(5e5, 5e5, 60.0, 16.0)).collect();
        let out = layout(&labels, &[], v, &p);
        assert_eq!(out.dropped(), 0);
        let rects: Vec<_> = out.rects().map(|(_, r)| r).collect();
        for (i, a) in rects.iter().enumerate() {
            for b in &rects[i + 1..] {
                assert_eq!(overlap_area(a, b), 0.0);
            }
        }
    }

    #[test]
    fn a_free_label_sits_where_it_asked() {
        let l = label(100.0, 100.0, 40.0, 16.0);
        let out = layout(&[l], &[], view(), &Params::default());
        assert_eq!(
            out.placements,
            vec![Placement::Placed {
                rect: l.nominal(),
                leader: None
            }]
        );
    }

    #[test]
    fn a_label_at_the_left_edge_flips_right_not_clipped() {
        // Asks for the anchor's left: there is no room, so it mirrors to the right, as
        // far from the anchor as it asked: no leader.
        let mut l = label(14.0, 100.0, 60.0, 16.0);
        l.offset = vec2(-66.0, -7.0);
        let out = layout(&[l], &[], view(), &Params::default());
        let r = out.placements[0].rect().unwrap();
        assert!(r.min.x >= view().min.x + 4.0, "{r:?}");
        assert!(r.min.x > l.anchor.x, "{r:?}");
        assert_eq!(out.placements[0].leader(), None);
    }

    #[test]
    fn two_labels_on_one_anchor_part() {
        let a = label(200.0, 150.0, 50.0, 16.0);
        let out = layout(&[a, a], &[], view(), &Params::default());
        let (r0, r1) = (
            out.placements[0].rect().unwrap(),
            out.placements[1].rect().unwrap(),
        );
        assert_eq!(r0, a.nominal());
        assert_eq!(overlap_area(&r0.expand(1.0), &r1.expand(1.0)), 0.0);
    }

    #[test]
    fn a_label_avoids_an_obstacle_when_it_can() {
        let l = label(200.0, 150.0, 50.0, 16.0);
        let out = layout(&[l], &[l.nominal()], view(), &Params::default());
        let r = out.placements[0].rect().unwrap();
        assert_eq!(overlap_area(&r, &l.nominal()), 0.0);
    }

    #[test]
    fn bad_input_is_dropped_with_its_reason() {
        let ok = label(100.0, 100.0, 40.0, 16.0);
        let nan = label(f32::NAN, 100.0, 40.0, 16.0);
        let neg = label(100.0, 100.0, -1.0, 16.0);
        let huge = label(100.0, 100.0, 4000.0, 16.0);
        let outside = label(-50.0, 100.0, 40.0, 16.0);
        let out = layout(
            &[nan, neg, huge, outside, ok],
            &[],
            view(),
            &Params::default(),
        );
        let reasons: Vec<_> = out
            .placements
            .iter()
            .map(|p| match p {
                Placement::Dropped(r) => Some(*r),
                Placement::Placed { .. } => None,
            })
            .collect();
        assert_eq!(
            reasons,
            vec![
                Some(DropReason::NotFinite),
                Some(DropReason::NotFinite),
                Some(DropReason::TooLarge),
                Some(DropReason::AnchorOutside),
                None
            ]
        );
        let empty = Rect::from_min_size(pos2(0.0, 0.0), vec2(5.0, 5.0));
        let out = layout(&[ok], &[], empty, &Params::default());
        assert_eq!(
            out.placements,
            vec![Placement::Dropped(DropReason::TooLarge)]
        );
        let bad = Rect::from_min_size(pos2(f32::NAN, 0.0), vec2(5.0, 5.0));
        let out = layout(&[ok], &[], bad, &Params::default());
        assert_eq!(out.dropped(), 1);
    }

    #[test]
    fn more_labels_than_room_are_dropped_not_overlapped() {
        let v = Rect::from_min_size(pos2(0.0, 0.0), vec2(100.0, 60.0));
        let labels: Vec<_> = (0..30).map(|_| label(50.0, 30.0, 45.0, 16.0)).collect();
        let p = Params::default();
        let out = layout(&labels, &[], v, &p);
        assert!(out.dropped() > 0);
        assert!(out.rects().count() >= 2, "{out:?}");
        valid_by_raster(&out, v, &p).unwrap();
    }

    #[test]
    fn the_shelf_bound_holds() {
        // 2·A/W + h_max ≤ H: next-fit decreasing height fits them (Coffman et al.).
        let inner = Rect::from_min_size(pos2(0.0, 0.0), vec2(200.0, 100.0));
        let sizes: Vec<Vec2> = (0..12).map(|k| vec2(30.0 + 7.0 * k as f32, 8.0)).collect();
        let area: f32 = sizes.iter().map(|s| s.x * s.y).sum();
        assert!(2.0 * area / 200.0 + 8.0 <= 100.0);
        let r = shelves(&sizes, &inner, 0.0).unwrap();
        assert!(r.iter().all(|r| inner.contains_rect(*r)));
    }

    fn arb_labels(n: usize) -> impl Strategy<Value = Vec<LabelBox>> {
        prop::collection::vec(
            (
                0.0f32..420.0,
                0.0f32..340.0,
                4.0f32..90.0,
                8.0f32..24.0,
                -80.0f32..80.0,
                -40.0f32..40.0,
            )
                .prop_map(|(x, y, w, h, dx, dy)| LabelBox {
                    anchor: pos2(x, y),
                    size: vec2(w, h),
                    offset: vec2(dx, dy),
                }),
            0..n,
        )
    }

    fn arb_obstacles() -> impl Strategy<Value = Vec<Rect>> {
        prop::collection::vec(
            (0.0f32..420.0, 0.0f32..340.0, 1.0f32..30.0)
                .prop_map(|(x, y, r)| Rect::from_center_size(pos2(x, y), vec2(r, r))),
            0..12,
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(192))]

        /// No overlaps, all inside, leader lines exactly when a label sits farther from
        /// its anchor than asked, and the same answer twice.
        #[test]
        fn layouts_are_valid_and_deterministic(
            labels in arb_labels(24), obstacles in arb_obstacles()
        ) {
            let p = Params::default();
            let out = layout(&labels, &obstacles, view(), &p);
            prop_assert_eq!(out.placements.len(), labels.len());
            if let Err(e) = valid_by_raster(&out, view(), &p) {
                return Err(TestCaseError::fail(e));
            }
            for (i, pl) in out.placements.iter().enumerate() {
                let l = &labels[i];
                match pl {
                    Placement::Placed { rect, leader } => {
                        let asked = distance_to(&l.nominal(), l.anchor);
                        let now = distance_to(rect, l.anchor);
                        prop_assert_eq!(leader.is_some(), now > asked + p.leader_slack);
                        if let Some([a, b]) = leader {
                            prop_assert_eq!(*a, l.anchor);
                            prop_assert!((distance_to(rect, *b)) < 1e-3);
                        }
                    }
                    Placement::Dropped(DropReason::AnchorOutside) => {
                        prop_assert!(!view().contains(l.anchor));
                    }
                    Placement::Dropped(why) => {
                        prop_assert_eq!(*why, DropReason::NoRoom, "label {:?}", l);
                    }
                }
            }
            prop_assert_eq!(layout(&labels, &obstacles, view(), &p), out);
        }

        /// With the room the shelf bound asks for, nothing is dropped.
        #[test]
        fn nothing_is_dropped_when_the_shelf_bound_holds(labels in arb_labels(40)) {
            let p = Params::default();
            let inner = view().shrink(p.margin);
            let labels: Vec<_> = labels.into_iter().filter(|l| view().contains(l.anchor)).collect();
            // The gap counts as part of each label for the bound.
            let area: f32 = labels.iter().map(|l| (l.size.x + p.gap) * (l.size.y + p.gap)).sum();
            let tallest = labels.iter().map(|l| l.size.y + p.gap).fold(0.0, f32::max);
            prop_assume!(2.0 * area / (inner.width() + p.gap) + tallest <= inner.height() + p.gap);
            let out = layout(&labels, &[], view(), &p);
            prop_assert_eq!(out.dropped(), 0, "{:?}", out);
        }

        /// Brute force on one or two labels in a small view: whenever an exhaustive search
        /// over a coarse grid finds spots for all of them, the layout drops none. (Two
        /// boxes that do not overlap are parted by a vertical or a horizontal line, so two
        /// labels fit somewhere exactly when they fit side by side or stacked, and the
        /// shelves try both. Three may fit only in an arrangement no shelf packing makes,
        /// e.g. a tall label beside two stacked ones: the layout then drops what the
        /// shelves cannot hold, and `nothing_is_dropped_when_the_shelf_bound_holds` states
        /// what it guarantees for any number.)
        #[test]
        fn small_cases_match_brute_force(
            sizes in prop::collection::vec((10.0f32..50.0, 8.0f32..20.0), 1..3),
            anchors in prop::collection::vec((0.0f32..80.0, 0.0f32..60.0), 3),
        ) {
            let v = Rect::from_min_size(pos2(0.0, 0.0), vec2(80.0, 60.0));
            let p = Params::default();
            let labels: Vec<_> = sizes.iter().zip(&anchors)
                .map(|(&(w, h), &(x, y))| label(x, y, w, h))
                .collect();
            let inner = v.shrink(p.margin);
            let spots = |l: &LabelBox| {
                let mut out = Vec::new();
                let mut y = inner.min.y;
                while y + l.size.y <= inner.max.y {
                    let mut x = inner.min.x;
                    while x + l.size.x <= inner.max.x {
                        out.push(Rect::from_min_size(pos2(x, y), l.size));
                        x += 8.0;
                    }
                    y += 8.0;
                }
                out
            };
            fn fits(ls: &[Vec<Rect>], chosen: &mut Vec<Rect>, gap: f32) -> bool {
                let Some(options) = ls.get(chosen.len()) else { return true };
                for r in options {
                    if chosen.iter().all(|c| !too_close(c, r, gap)) {
                        chosen.push(*r);
                        if fits(ls, chosen, gap) {
                            return true;
                        }
                        chosen.pop();
                    }
                }
                false
            }
            let options: Vec<_> = labels.iter().map(spots).collect();
            let possible = fits(&options, &mut Vec::new(), p.gap);
            let out = layout(&labels, &[], v, &p);
            if possible {
                prop_assert_eq!(out.dropped(), 0, "{:?}", out);
            }
            if let Err(e) = valid_by_raster(&out, v, &p) {
                return Err(TestCaseError::fail(e));
            }
        }
    }
}

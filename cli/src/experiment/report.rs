//! `--report DIR`: a Markdown page with the measured tables beside the
//! seed paper's, and SVG plots in the manner of its figures.

use std::fmt::Write;
use std::path::Path;

use plotters::prelude::*;

use super::store::Header;
use super::summary::CaseSummary;
use csa_core::planner::completeness::MODIFICATION_STEPS;

/// The paper's Table 2 by robots: the rows sum to the robot count (5010
/// for 5000, as printed), so its unit is the neighbourhood, 0 to 5 rounds.
const TABLE_2: [(usize, [usize; 6]); 4] = [
    (500, [490, 8, 2, 0, 0, 0]),
    (1000, [973, 19, 6, 2, 0, 0]),
    (3000, [2910, 66, 15, 8, 1, 0]),
    (5000, [4803, 122, 64, 14, 5, 2]),
];

/// The paper's bench (section 4, Figs. 5-6): of 1000 tests, 974 complete
/// without modification; of the others, repaired by dl = 0.001, 0.005, 0.01.
const BENCH_UNMODIFIED: usize = 974;
const BENCH_REPAIRED_BY_DL: [usize; 5] = [22, 2, 1, 0, 0];

/// What the paper reports, in words, where it gives no table.
const PAPER_SAYS: [(&str, &str); 2] = [
    (
        "coordination",
        "on 1000 bench tests (Fig. 7) direct coordination is noticeably faster than two-phase, and two-phase completed only six scenarios more, each of which direct coordination completed after one modification round.",
    ),
    (
        "distributions",
        "on 1000 bench tests (Fig. 8) uniform targets converge faster than bivariate normal ones, whose convergence times are nevertheless comparable.",
    ),
];

/// Writes `DIR/README.md` and its plots.
pub fn write(
    dir: &Path,
    header: &Header,
    summaries: &[CaseSummary],
    results: &Path,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# csa experiment `{}`{}{}: measured beside the seed paper\n",
        header.suite,
        match header.cases.first().map(|c| c.layout.as_str()) {
            Some(l) if header.suite != "populations" && l != "bench19" => format!(" on `{l}`"),
            _ => String::new(),
        },
        if header.envelope_mm == csa_core::assignment::DEFAULT_ENVELOPE_MM {
            String::new()
        } else {
            format!(", adjacent fibres {} mm apart", header.envelope_mm)
        }
    );
    let _ = writeln!(
        md,
        "Made by `{}` (results `{}`), csa {}, on {}; report written {}.\n",
        command(header),
        results.display(),
        env!("CARGO_PKG_VERSION"),
        machine(),
        today()
    );
    md.push_str("Scenarios actually recorded:\n\n| case | robots | scenarios | could not run |\n|---|---:|---:|---:|\n");
    for s in summaries {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} |",
            s.case, s.robots, s.scenarios, s.errors
        );
    }
    rounds_table(&mut md, summaries);
    neighbourhood_table(&mut md, summaries);
    if summaries.iter().any(|s| s.planned > 0) {
        planned_tables(&mut md, summaries);
    }
    if let Some(text) = PAPER_SAYS
        .iter()
        .find(|(suite, _)| *suite == header.suite)
        .map(|(_, t)| t)
    {
        let _ = writeln!(md, "\nThe paper on this experiment: {text}");
    }
    let mut plots = vec![
        (
            "rounds.svg",
            "Scenarios by modification rounds (the paper's Fig. 5, Table 2)",
        ),
        ("dl.svg", "Repaired scenarios by dl (the paper's Fig. 6)"),
    ];
    let labels: Vec<String> = (0..=5).map(|k| k.to_string()).collect();
    bars(
        &dir.join("rounds.svg"),
        "Scenarios by modification rounds",
        "rounds",
        &labels,
        &summaries
            .iter()
            .map(|s| (s.case.clone(), s.rounds.map(|n| n as f64).to_vec()))
            .collect::<Vec<_>>(),
    )?;
    let dl_labels: Vec<String> = MODIFICATION_STEPS.iter().map(|d| d.to_string()).collect();
    bars(
        &dir.join("dl.svg"),
        "Scenarios repaired, by dl",
        "dl",
        &dl_labels,
        &summaries
            .iter()
            .map(|s| (s.case.clone(), s.repaired_by_dl.map(|n| n as f64).to_vec()))
            .collect::<Vec<_>>(),
    )?;
    if summaries.iter().any(|s| s.planned > 0) {
        convergence(&dir.join("convergence.svg"), summaries)?;
        let pct = |n: usize, of: usize| 100.0 * n as f64 / of.max(1) as f64;
        bars(
            &dir.join("completeness.svg"),
            "Complete scenarios (%)",
            "case",
            &summaries.iter().map(|s| s.case.clone()).collect::<Vec<_>>(),
            &[
                (
                    "complete".to_string(),
                    summaries
                        .iter()
                        .map(|s| pct(s.complete, s.planned))
                        .collect(),
                ),
                (
                    "by the field alone".to_string(),
                    summaries
                        .iter()
                        .map(|s| pct(s.field_complete, s.planned))
                        .collect(),
                ),
            ],
        )?;
        plots.push((
            "convergence.svg",
            "Fraction of scenarios complete by coordination time (the paper's Fig. 7)",
        ));
        plots.push((
            "completeness.svg",
            "Complete scenarios per case (the paper's Fig. 8 compares distributions)",
        ));
    }
    md.push_str("\n## Plots\n\n");
    for (file, title) in plots {
        let _ = writeln!(md, "{title}:\n\n![{title}]({file})\n");
    }
    crate::files::write_atomically(&dir.join("README.md"), &md)
}

/// The command that makes this run again (its parameter file aside).
fn command(header: &Header) -> String {
    let mut cmd = format!(
        "csa experiment {} --trials {} --seed {} --mode {}",
        header.suite, header.trials, header.first_seed, header.mode
    );
    let layouts: Vec<&str> = header.cases.iter().map(|c| c.layout.as_str()).collect();
    if header.suite == "populations" {
        let sizes: Vec<&str> = layouts
            .iter()
            .filter_map(|l| l.strip_prefix("hex:"))
            .collect();
        if sizes != ["500", "1000", "3000", "5000"] {
            let _ = write!(cmd, " --sizes {}", sizes.join(","));
        }
    } else if let Some(l) = layouts.first().filter(|l| **l != "bench19") {
        let _ = write!(cmd, " --layout {l}");
    }
    if header.envelope_mm != csa_core::assignment::DEFAULT_ENVELOPE_MM {
        let _ = write!(cmd, " --envelope {}", header.envelope_mm);
    }
    if header.params != csa_core::planner::CapfParams::default() {
        cmd.push_str(" --params FILE.toml");
    }
    if let Some(s) = header.shard {
        let _ = write!(cmd, " --shard {s}");
    }
    cmd
}

fn rounds_table(md: &mut String, summaries: &[CaseSummary]) {
    md.push_str("\n## Modification rounds\n\nPer scenario: scenarios by the most rounds any neighbourhood needed (5 includes the scenarios no round repaired), and the scenarios repaired by each dl.\n\n");
    md.push_str("| case | source | scenarios | 0 | 1 | 2 | 3 | 4 | 5 | not repaired | repaired by dl 0.001 / 0.005 / 0.01 / 0.05 / 0.1 |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n");
    for s in summaries {
        let r = s.rounds;
        let d = s.repaired_by_dl;
        let _ = writeln!(
            md,
            "| {} | measured | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} / {} / {} / {} |",
            s.case,
            s.scenarios - s.errors,
            r[0],
            r[1],
            r[2],
            r[3],
            r[4],
            r[5],
            s.unrepaired,
            d[0],
            d[1],
            d[2],
            d[3],
            d[4]
        );
        if s.robots == 19 {
            let d = BENCH_REPAIRED_BY_DL;
            let _ = writeln!(
                md,
                "| {} | paper, section 4 | 1000 | {BENCH_UNMODIFIED} | | | | | | | {} / {} / {} / {} / {} |",
                s.case, d[0], d[1], d[2], d[3], d[4]
            );
        }
    }
}

fn neighbourhood_table(md: &mut String, summaries: &[CaseSummary]) {
    md.push_str("\n### Per neighbourhood (the unit of the paper's Table 2)\n\nNeighbourhoods by the rounds they needed, the mean per scenario (5 includes those no round repaired). The paper's Table 2 rows sum to the robot count, so they count neighbourhoods (its text speaks of 1000 tests each; we read the rows as the count of a typical test).\n\n");
    md.push_str("| case | source | 0 | 1 | 2 | 3 | 4 | 5 | not repaired |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for s in summaries {
        let m = s.neighbourhood_rounds_mean;
        let _ = writeln!(
            md,
            "| {} | measured, mean of {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            s.case,
            s.scenarios - s.errors,
            m[0],
            m[1],
            m[2],
            m[3],
            m[4],
            m[5],
            s.unrepaired_neighbourhoods_mean
        );
        if let Some((_, t)) = TABLE_2.iter().find(|(n, _)| *n == s.robots) {
            let _ = writeln!(
                md,
                "| {} | paper, Table 2 | {} | {} | {} | {} | {} | {} | |",
                s.case, t[0], t[1], t[2], t[3], t[4], t[5]
            );
        }
    }
}

fn planned_tables(md: &mut String, summaries: &[CaseSummary]) {
    md.push_str("\n## Coordination\n\nComplete: every robot on target and the plan verified. The paper reports 97.4% of bench scenarios complete without modification; the goal set for csa is every robot arriving in at least 99.9% of scenarios and a coordination time within 1.3x the kinematic lower bound.\n\n");
    md.push_str("| case | planned | complete | by the field alone | unsafe | robots arrived | by the field | mean coordination (s) | / lower bound | min clearance (mm) | median plan (ms) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    let opt = |v: Option<f64>, digits: usize| v.map_or("-".into(), |x| format!("{x:.digits$}"));
    for s in summaries.iter().filter(|s| s.planned > 0) {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} of {} | {} | {} | {} | {} | {:.0} |",
            s.case,
            s.planned,
            s.complete,
            s.field_complete,
            s.unsafe_plans,
            s.robots_arrived,
            s.robots_planned,
            s.robots_by_field,
            opt(s.mean_coordination_s, 1),
            opt(s.mean_time_ratio, 2),
            opt(s.min_clearance_mm, 3),
            s.median_ms[2]
        );
    }
    for s in summaries.iter().filter(|s| s.revised > 0) {
        let _ = writeln!(
            md,
            "\n{}: {} of {} scenarios complete in the end. The {} whose plan left robots short had the assignment revised (the pairs left short struck from the matching, the targets assigned and planned again, at most `--revisions` times, the better plan kept): in the end {} of the {} targets their kept assignments give are observed ({} as first assigned).",
            s.case,
            s.complete_revised,
            s.planned,
            s.revised,
            s.revised_observed[0],
            s.revised_observed[1],
            s.revised_observed[2]
        );
    }
    md.push_str("\n## The completeness condition against the field alone\n\nRows: what the condition (after the rounds) predicts; columns: whether the field alone brought every robot in (per scenario, and per neighbourhood: all its members).\n\n");
    md.push_str("| case | per | predicted complete: field complete | predicted complete: field incomplete | predicted incomplete: field complete | predicted incomplete: field incomplete |\n|---|---|---:|---:|---:|---:|\n");
    for s in summaries.iter().filter(|s| s.planned > 0) {
        for (per, m) in [
            ("scenario", s.scenario_confusion),
            ("neighbourhood", s.neighbourhood_confusion),
        ] {
            let _ = writeln!(
                md,
                "| {} | {per} | {} | {} | {} | {} |",
                s.case, m[0][0], m[0][1], m[1][0], m[1][1]
            );
        }
    }
}

/// The colour of series `k`.
fn colour(k: usize) -> RGBColor {
    const PALETTE: [RGBColor; 6] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    PALETTE[k % PALETTE.len()]
}

/// Grouped bars: one group per label, one bar per series.
fn bars(
    path: &Path,
    title: &str,
    x_desc: &str,
    labels: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let top = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .fold(1.0, f64::max)
        * 1.1;
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let n = labels.len();
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(-0.5f64..n as f64 - 0.5, 0f64..top)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.max(2))
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 0.01 && k >= 0.0 && (k as usize) < n {
                labels[k as usize].clone()
            } else {
                String::new()
            }
        })
        .x_desc(x_desc)
        .y_desc("scenarios")
        .draw()
        .map_err(|e| err(&e))?;
    let width = 0.8 / series.len().max(1) as f64;
    for (k, (name, values)) in series.iter().enumerate() {
        let c = colour(k);
        chart
            .draw_series(values.iter().enumerate().map(|(i, &v)| {
                let x0 = i as f64 - 0.4 + k as f64 * width;
                Rectangle::new([(x0, 0.0), (x0 + width * 0.95, v)], c.filled())
            }))
            .map_err(|e| err(&e))?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Per case, the fraction of its planned scenarios complete by each
/// coordination time: where the curve stops short of 1, plans were not
/// complete.
fn convergence(path: &Path, summaries: &[CaseSummary]) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let t_max = summaries
        .iter()
        .flat_map(|s| s.coordination_times_s.iter().copied())
        .fold(1.0, f64::max)
        * 1.05;
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Scenarios complete by coordination time",
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..t_max, 0f64..1.0)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("coordination time (s)")
        .y_desc("fraction of scenarios")
        .draw()
        .map_err(|e| err(&e))?;
    for (k, s) in summaries.iter().filter(|s| s.planned > 0).enumerate() {
        let c = colour(k);
        let n = s.planned as f64;
        let mut points = vec![(0.0, 0.0)];
        for (i, &t) in s.coordination_times_s.iter().enumerate() {
            points.push((t, i as f64 / n));
            points.push((t, (i + 1) as f64 / n));
        }
        points.push((t_max, s.coordination_times_s.len() as f64 / n));
        chart
            .draw_series(LineSeries::new(points, c.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(s.case.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// The machine, for the record: CPU model and cores.
fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, m)| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{model}, {cores} cores, {}", std::env::consts::OS)
}

/// Today's date (UTC), `YYYY-MM-DD`: the days since 1970 turned into a
/// civil date (H. Hinnant's algorithm; no date crate for one line).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}")
}

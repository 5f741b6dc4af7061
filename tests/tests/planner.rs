//! The planner view in a real headless Chromium: plan the bench in the
//! browser's worker, scrub the timeline, download and read the YAML, see
//! an input error, and plan 500 robots. Prints the browser's planning
//! times. Ignored by a plain `cargo test` (needs the built console and
//! Chromium); `make test` runs it.

use std::time::{Duration, Instant};

use csa_tests::page::{click, page_text, screenshot, set_value, text};
use csa_tests::{Browser, RunningGateway, artifacts_dir};
use fantoccini::{Client, Locator};

/// Clicks Plan and waits for the results; the browser's time (ms).
async fn plan(c: &Client, budget: Duration) -> f64 {
    click(c, "plan").await;
    let deadline = Instant::now() + budget;
    loop {
        if let Ok(e) = c.find(Locator::Css("[data-testid=browser-ms]")).await {
            let t = e.text().await.unwrap();
            if let Some(ms) = t.strip_suffix(" ms").and_then(|m| m.parse::<f64>().ok()) {
                return ms;
            }
        }
        if let Ok(e) = c.find(Locator::Css("[data-testid=error]")).await {
            panic!("planning failed: {}", e.text().await.unwrap());
        }
        if Instant::now() > deadline {
            panic!(
                "no result within {budget:?}; the page says:
{}",
                page_text(c).await
            );
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn beta_x2(c: &Client, id: u32) -> f64 {
    c.find(Locator::Css(&format!(
        r#"g.robot[data-id="{id}"] line.beta-arm"#
    )))
    .await
    .unwrap()
    .attr("x2")
    .await
    .unwrap()
    .unwrap()
    .parse()
    .unwrap()
}

#[tokio::test]
#[ignore = "needs a built console and Chromium: run by make test"]
async fn the_planner_plans_plays_and_exports_in_the_browser() {
    let gateway = RunningGateway::start().await;
    let browser = Browser::start().await;
    let c = &browser.client;
    c.goto(&gateway.url()).await.unwrap();
    c.wait()
        .at_most(Duration::from_secs(20))
        .for_element(Locator::Css("[data-testid=plan]"))
        .await
        .expect("the console renders");

    let ms19 = plan(c, Duration::from_secs(30)).await;
    assert_eq!(text(c, "complete").await, "yes");
    assert_eq!(text(c, "arrived").await, "19 of 19");
    assert!(text(c, "verified").await.starts_with("no collision"));
    // The neighbourhoods are coloured by their verdicts.
    let coloured = c.find_all(Locator::Css("svg.plane path.annulus.ok, svg.plane path.annulus.repaired, svg.plane path.annulus.risk")).await.unwrap();
    assert_eq!(coloured.len(), 19);
    // Students move a slider and the completeness condition follows.
    let risky = |c: &Client| {
        let c = c.clone();
        async move {
            c.find_all(Locator::Css("svg.plane path.annulus.risk"))
                .await
                .unwrap()
                .len()
        }
    };
    let before = (text(c, "live-condition").await, risky(c).await);
    set_value(c, "param-envelope_mm", "12", "change").await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let wide = (text(c, "live-condition").await, risky(c).await);
    assert_ne!(before.0, wide.0, "the condition text follows D");
    assert!(
        wide.1 > before.1,
        "a wider envelope fails more neighbourhoods: {before:?} -> {wide:?}"
    );
    set_value(c, "param-envelope_mm", "7", "change").await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(text(c, "live-condition").await, before.0);
    // The URL carries the scenario.
    let url = c.current_url().await.unwrap();
    assert!(url.query().unwrap_or("").contains("seed=1"), "{url}");

    // Scrub to the middle: an arm has moved.
    let before: Vec<f64> = futures_collect(c, 19).await;
    let end: f64 = text(c, "time")
        .await
        .split(" / ")
        .nth(1)
        .unwrap()
        .trim_end_matches(" s")
        .parse()
        .unwrap();
    set_value(c, "scrubber", &format!("{}", end / 2.0), "input").await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let after: Vec<f64> = futures_collect(c, 19).await;
    assert!(
        before.iter().zip(&after).any(|(a, b)| (a - b).abs() > 0.1),
        "no arm moved: {before:?} {after:?}"
    );
    // The plots are drawn.
    c.find(Locator::Css("[data-testid=plot-on-target] polyline"))
        .await
        .unwrap();
    c.find(Locator::Css("[data-testid=plot-clearance] polyline"))
        .await
        .unwrap();

    // Download the paper's YAML (the link's blob) and read it with the core.
    let yaml = c
        .execute_async(
            "const done = arguments[arguments.length - 1];
             fetch(document.querySelector('[data-testid=download-yaml]').href).then(r => r.text()).then(done);",
            vec![],
        )
        .await
        .unwrap();
    let yaml = yaml.as_str().unwrap().to_string();
    let (trajectory, start) =
        csa_core::Trajectory::from_paper_yaml(&yaml).expect("the YAML parses");
    assert_eq!(start.len(), 19);
    assert!(trajectory.duration_s() > 0.0);
    std::fs::write(artifacts_dir().join("console-bench19.yaml"), &yaml).unwrap();

    c.execute("window.scrollTo(0, 0)", vec![]).await.unwrap();
    screenshot(c, "console-planned-bench19.png").await;

    // d >= D: the error is next to the inputs and Plan is off.
    set_value(c, "param-safety_mm", "8", "change").await;
    let err = text(c, "params-error").await;
    assert!(
        err.contains("must be smaller than the envelope D = 7 mm"),
        "{err}"
    );
    let disabled = c
        .find(Locator::Css("[data-testid=plan]"))
        .await
        .unwrap()
        .attr("disabled")
        .await
        .unwrap();
    assert!(disabled.is_some(), "Plan is disabled while d >= D");
    screenshot(c, "console-error.png").await;
    set_value(c, "param-safety_mm", "4", "change").await;

    // A neighbourhood's numbers on click.
    c.execute(
        "document.querySelector('g.robot[data-id=\"1\"] path.annulus').dispatchEvent(new MouseEvent('click', { bubbles: true }))",
        vec![],
    )
    .await
    .unwrap();
    let numbers = text(c, "neighbourhood").await;
    assert!(
        numbers.contains("Neighbourhood of robot 1") && numbers.contains("smallest eigenvalue"),
        "{numbers}"
    );

    // Open the plan file it made: read and verified again in the worker.
    let plan_json = c
        .execute_async(
            "const done = arguments[arguments.length - 1];
             fetch(document.querySelector('[data-testid=download-plan]').href).then(r => r.text()).then(done);",
            vec![],
        )
        .await
        .unwrap();
    let plan_json = plan_json.as_str().unwrap().to_string();
    csa_core::PlanDocument::from_json(&plan_json).expect("the plan JSON reads");
    let plan_file = artifacts_dir().join("console-plan.json");
    std::fs::write(&plan_file, &plan_json).unwrap();
    c.find(Locator::Css("[data-testid=open-plan]"))
        .await
        .unwrap()
        .send_keys(plan_file.to_str().unwrap())
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_eq!(text(c, "complete").await, "yes");
    assert!(text(c, "verified").await.starts_with("no collision"));

    // Fibres are kept the envelope D = 7 mm apart by default, and seed 1's
    // neighbourhoods all hold; with 5 mm, planned again, some fail (the
    // plan still completes), and the link says so.
    assert_eq!(risky(c).await, 0, "seed 1 holds everywhere at 7 mm");
    set_value(c, "param-fibre_spacing_mm", "5", "change").await;
    click(c, "plan").await;
    let deadline = Instant::now() + Duration::from_secs(60);
    while risky(c).await == 0
        || c.find(Locator::Css("[data-testid=browser-ms]"))
            .await
            .is_err()
    {
        assert!(
            Instant::now() < deadline,
            "no failing neighbourhood with 5 mm: {}",
            page_text(c).await
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    assert_eq!(text(c, "complete").await, "yes");
    let url = c.current_url().await.unwrap();
    assert!(url.query().unwrap_or("").contains("spacing=5"), "{url}");
    set_value(c, "param-fibre_spacing_mm", "7", "change").await;

    // 500 robots.
    set_value(c, "layout", "hex", "change").await;
    set_value(c, "hex-n", "500", "change").await;
    c.wait()
        .at_most(Duration::from_secs(20))
        .for_element(Locator::Css(r#"g.robot[data-id="500"]"#))
        .await
        .expect("500 robots drawn");
    // Cancel: the worker stops, the page says so and can plan again.
    click(c, "plan").await;
    c.wait()
        .at_most(Duration::from_secs(10))
        .for_element(Locator::Css("[data-testid=cancel]"))
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(500)).await;
    click(c, "cancel").await;
    assert_eq!(text(c, "error").await, "cancelled");
    let ms500 = plan(c, Duration::from_secs(900)).await;
    let arrived = text(c, "arrived").await;
    // Playback at 500 robots: the frames the browser draws in 2 s of play.
    set_value(c, "scrubber", "0", "input").await;
    click(c, "play").await;
    let fps = c
        .execute_async(
            "const done = arguments[arguments.length - 1];
             let frames = 0; const t0 = performance.now();
             function count() { frames++; if (performance.now() - t0 < 2000) requestAnimationFrame(count); else done(frames / ((performance.now() - t0) / 1000)); }
             requestAnimationFrame(count);",
            vec![],
        )
        .await
        .unwrap()
        .as_f64()
        .unwrap();
    let played: f64 = text(c, "time")
        .await
        .split(" / ")
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(played > 0.0, "playback advanced");
    click(c, "play").await;
    eprintln!(
        "planning in the browser (worker, request to result): 19 robots {ms19:.0} ms (goal 50 ms), 500 robots {ms500:.0} ms (goal 300 ms); 500 robots: {arrived} on target; playback at 500 robots {fps:.0} frames/s"
    );
    std::fs::write(
        artifacts_dir().join("browser-planning.txt"),
        format!("19 robots: {ms19:.0} ms\n500 robots: {ms500:.0} ms ({arrived} on target)\nplayback, 500 robots: {fps:.0} frames/s\n"),
    )
    .unwrap();
    c.execute("window.scrollTo(0, 0)", vec![]).await.unwrap();
    screenshot(c, "console-planned-hex500.png").await;

    // 5000 robots drawn, with less detail zoomed out.
    let t0 = Instant::now();
    set_value(c, "hex-n", "5000", "change").await;
    c.wait()
        .at_most(Duration::from_secs(60))
        .for_element(Locator::Css(r#"g.robot[data-id="5000"]"#))
        .await
        .expect("5000 robots drawn");
    let annuli = c
        .find_all(Locator::Css("svg.plane path.annulus"))
        .await
        .unwrap()
        .len();
    assert_eq!(
        annuli, 0,
        "zoomed out on 5000 robots the annuli are left out"
    );
    eprintln!("5000 robots drawn in {:.1} s", t0.elapsed().as_secs_f64());

    // The explore view: two scenarios, direct and two-phase.
    set_value(c, "hex-n", "19", "change").await;
    click(c, "tab-explore").await;
    set_value(c, "explore-n", "2", "change").await;
    click(c, "explore-run").await;
    c.wait()
        .at_most(Duration::from_secs(120))
        .for_element(Locator::Css("[data-testid=cases] tbody tr:nth-child(2)"))
        .await
        .expect("explore results");
    c.find(Locator::Css("[data-testid=plot-rounds] rect"))
        .await
        .unwrap();
    screenshot(c, "console-explore.png").await;
    browser.close().await;
}

/// Every robot's beta-arm end x, robots 1..=n.
async fn futures_collect(c: &Client, n: u32) -> Vec<f64> {
    let mut v = Vec::new();
    for id in 1..=n {
        v.push(beta_x2(c, id).await);
    }
    v
}

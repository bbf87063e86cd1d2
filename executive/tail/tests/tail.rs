//! Behaviour of `analyse` on synthetic runs whose tails are known: interval coverage over many
//! seeds, clustering detected and declustered, i.i.d. runs not flagged, histograms against series,
//! out-of-sample validation, failed checks carried beside the figures, and the errors.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use timing_tail::{
    FitBasis, Gpd, Input, Method, Options, TailError, TailReport, ThresholdRule, Verdict, analyse,
    empirical_exceedance, summary, svg,
};

const RATE: f64 = 3.6e6;

fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

fn uniform(r: &mut StdRng) -> f64 {
    1.0 - r.random::<f64>()
}

/// 200 µs plus a GPD(40 µs, shape) excess: above any threshold the excesses are exactly GPD,
/// with scale 40 + shape·(u − 200).
fn gpd_series(n: usize, shape: f64, seed: u64) -> Vec<f64> {
    let g = Gpd { scale: 40.0, shape };
    let mut r = rng(seed);
    (0..n).map(|_| 200.0 + g.isf(uniform(&mut r))).collect()
}

fn run(series: &[f64], deadline: f64, bounds: &[f64], seed: u64) -> TailReport {
    analyse(Input::Series(series), RATE, deadline, bounds, &Options { seed, ..Options::default() }).expect("a report")
}

fn inside(x: f64, i: [f64; 2]) -> bool {
    i[0] <= x && x <= i[1]
}

/// Interval coverage over `seeds` runs of `n` releases from a GPD tail of `shape`: shape, scale at
/// the chosen threshold, P(> b) for a b with true p = 1e-4, and the latency at 1e-5 per release.
fn coverage(shape: f64, n: usize, seeds: u64) -> [f64; 4] {
    let g = Gpd { scale: 40.0, shape };
    let bound = 200.0 + g.isf(1e-4);
    let latency = 200.0 + g.isf(1e-5);
    let mut hits = [0u32; 4];
    for seed in 0..seeds {
        let s = gpd_series(n, shape, 1000 + seed);
        let options = Options { seed, quantile_levels: vec![1e-5], ..Options::default() };
        let r = analyse(Input::Series(&s), RATE, bound, &[], &options).expect("a report");
        let scale_at_u = 40.0 + shape * (r.threshold_us - 200.0);
        hits[0] += u32::from(inside(shape, r.shape.interval));
        hits[1] += u32::from(inside(scale_at_u, r.scale.interval));
        hits[2] += u32::from(inside(1e-4, r.deadline().interval));
        hits[3] += u32::from(inside(latency, r.quantiles[0].interval));
    }
    hits.map(|h| f64::from(h) / seeds as f64)
}

fn assert_nominal(shape: f64, cover: [f64; 4]) {
    // 95 % nominal over 200 seeds: a binomial band of about ±3.5 standard errors.
    for (what, c) in ["shape", "scale", "P(> b)", "pWCET"].iter().zip(cover) {
        assert!((0.88..=0.99).contains(&c), "shape {shape}: {what} interval covers the truth in {c} of the seeds");
    }
}

#[test]
fn intervals_cover_an_exponential_tail_at_their_nominal_rate() {
    assert_nominal(0.0, coverage(0.0, 3000, 200));
}

#[test]
fn intervals_cover_a_heavy_tail_at_their_nominal_rate() {
    assert_nominal(0.2, coverage(0.2, 3000, 200));
}

#[test]
fn intervals_cover_a_bounded_tail_at_their_nominal_rate() {
    assert_nominal(-0.3, coverage(-0.3, 3000, 200));
}

/// Background 100 µs + Exp(30 µs); with probability 1/100 per release a stall delays the next 4
/// or 5 releases to about 2 ms. Returns the series and the number of bursts.
fn burst_series(n: usize, seed: u64) -> (Vec<f64>, usize) {
    let mut r = rng(seed);
    let mut s = Vec::with_capacity(n);
    let mut bursts = 0;
    while s.len() < n {
        if r.random::<f64>() < 0.01 && s.len() + 5 < n {
            bursts += 1;
            let len = if r.random::<bool>() { 4 } else { 5 };
            s.extend((0..len).map(|_| 2000.0 - 300.0 * uniform(&mut r).ln()));
            // The host recovers before another stall.
            s.extend((0..5).map(|_| 100.0 - 30.0 * uniform(&mut r).ln()));
        } else {
            s.push(100.0 - 30.0 * uniform(&mut r).ln());
        }
    }
    s.truncate(n);
    (s, bursts)
}

#[test]
fn bursts_are_flagged_as_clustered_and_declustered_into_their_length() {
    for seed in 0..8 {
        let (s, bursts) = burst_series(20_000, seed);
        let sut = run(&s, 3000.0, &[], seed);
        assert_eq!(sut.checks.independence.verdict, Verdict::Fail, "seed {seed}");
        assert_eq!(sut.checks.extremal_index.verdict, Verdict::Fail, "seed {seed}");
        assert!(sut.checks.extremal_index.statistic.unwrap() < 0.5, "seed {seed}: {:?}", sut.checks.extremal_index);
        let c = sut.clusters.as_ref().expect("clusters of a series");
        assert!(c.used_for_fit && sut.fit_basis == FitBasis::ClusterMaxima, "seed {seed}");
        let of_burst_length: u64 = c.sizes.iter().filter(|s| (4..=5).contains(&s.size)).map(|s| s.count).sum();
        assert!(
            (of_burst_length as f64 - bursts as f64).abs() <= 0.15 * bursts as f64,
            "seed {seed}: {of_burst_length} clusters of 4–5 against {bursts} bursts: {:?}",
            c.sizes
        );
        // Clusters of more than one exceedance are the bursts (two only where stalls follow closely).
        let (k, total) =
            c.sizes.iter().filter(|s| s.size > 1).fold((0, 0), |(k, t), s| (k + s.count, t + s.size * s.count));
        let mean = total as f64 / k as f64;
        assert!(
            (4.0..=5.5).contains(&mean),
            "seed {seed}: bursts of 4–5 declustered into clusters of mean size {mean}"
        );
        // The clustering caveat sits beside the deadline figure and the pWCETs.
        assert!(sut.deadline().caveats.iter().any(|k| k.contains("cluster")), "seed {seed}");
        assert!(sut.quantiles.iter().all(|q| q.caveats.iter().any(|k| k.contains("cluster"))));
        assert!(sut.deadline().bursts_per_hour.is_some());
    }
}

/// Max-autoregressive series X_t = max(φX_{t−1}, (1−φ)Z_t), Z unit Fréchet, log-transformed to a
/// light tail: its extremal index is 1 − φ.
fn armax_series(n: usize, phi: f64, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    let mut x: f64 = 1.0;
    (0..n)
        .map(|_| {
            let z = -1.0 / uniform(&mut r).ln();
            x = (phi * x).max((1.0 - phi) * z);
            100.0 + 20.0 * x.ln()
        })
        .collect()
}

/// AR(1) with φ = 0.9 and exponential innovations.
fn ar1_series(n: usize, seed: u64) -> Vec<f64> {
    let mut r = rng(seed);
    let mut x = 10.0;
    (0..n)
        .map(|_| {
            x = 0.9 * x - uniform(&mut r).ln();
            100.0 + 10.0 * x
        })
        .collect()
}

#[test]
fn serially_dependent_series_are_flagged_with_an_extremal_index_well_below_one() {
    for seed in 0..6 {
        let sut = run(&armax_series(10_000, 0.8, seed), 1000.0, &[], seed);
        let theta = sut.checks.extremal_index.statistic.unwrap();
        assert!((0.1..0.4).contains(&theta), "seed {seed}: ARMAX θ = 0.2, estimated {theta}");
        assert_eq!(sut.checks.extremal_index.verdict, Verdict::Fail);
        assert_eq!(sut.checks.independence.verdict, Verdict::Fail);
        let c = sut.clusters.unwrap();
        assert!(c.used_for_fit && (2.5..8.0).contains(&c.mean_size), "seed {seed}: {c:?}");

        let sut = run(&ar1_series(10_000, seed), 1000.0, &[], seed);
        assert!(sut.checks.extremal_index.statistic.unwrap() < 0.6, "seed {seed}: {:?}", sut.checks.extremal_index);
        assert_eq!(sut.checks.independence.verdict, Verdict::Fail);
        assert_eq!(sut.fit_basis, FitBasis::ClusterMaxima);
    }
}

#[test]
fn iid_series_are_flagged_as_clustered_only_at_about_the_tests_level() {
    let seeds = 200;
    let (mut independence, mut theta, mut declustered) = (0, 0, 0);
    for seed in 0..seeds {
        let sut = run(&gpd_series(3000, 0.0, 5000 + seed), 1000.0, &[], seed);
        independence += u32::from(sut.checks.independence.verdict == Verdict::Fail);
        theta += u32::from(sut.checks.extremal_index.verdict == Verdict::Fail);
        declustered += u32::from(sut.fit_basis == FitBasis::ClusterMaxima);
    }
    let rate = |k: u32| f64::from(k) / seeds as f64;
    // Ljung–Box at α = 5 %: about 10 of 200, binomial band 1–10 %.
    assert!((0.01..=0.10).contains(&rate(independence)), "Ljung–Box failed {independence} of {seeds}");
    assert!(rate(theta) <= 0.05, "θ flagged {theta} of {seeds}");
    assert!(rate(declustered) <= 0.12, "declustered {declustered} of {seeds}");
}

/// HDR-like recording: 3 significant digits.
fn hdr(series: &[f64]) -> Vec<(f64, u64)> {
    let mut bins: Vec<(f64, u64)> = Vec::new();
    let mut rounded: Vec<f64> = series
        .iter()
        .map(|&x| {
            let step = 10f64.powf(x.log10().floor() - 2.0);
            (x / step).floor() * step + step / 2.0
        })
        .collect();
    rounded.sort_by(f64::total_cmp);
    for x in rounded {
        match bins.last_mut() {
            Some((v, c)) if *v == x => *c += 1,
            _ => bins.push((x, 1)),
        }
    }
    bins
}

#[test]
fn a_histogram_fits_like_its_series_and_reports_the_order_checks_as_not_available() {
    for seed in 0..5 {
        let s = gpd_series(30_000, 0.1, 9000 + seed);
        let bins = hdr(&s);
        let series = run(&s, 1000.0, &[], seed);
        let sut = analyse(Input::Histogram(&bins), RATE, 1000.0, &[], &Options { seed, ..Options::default() }).unwrap();
        let width = series.shape.interval[1] - series.shape.interval[0];
        assert!(
            (sut.shape.value - series.shape.value).abs() < 0.1 * width,
            "seed {seed}: {:?} against {:?}",
            sut.shape,
            series.shape
        );
        let ratio = sut.deadline().p_per_release / series.deadline().p_per_release;
        assert!((0.8..1.25).contains(&ratio), "seed {seed}: P(> deadline) ratio {ratio}");
        assert!((sut.threshold_us / series.threshold_us - 1.0).abs() < 0.01);
        for c in [&sut.checks.independence, &sut.checks.extremal_index, &sut.checks.stationarity] {
            assert_eq!(c.verdict, Verdict::NotAvailable);
            assert_eq!(c.note, "not available: only the histogram was kept");
        }
        assert_ne!(sut.checks.fit.verdict, Verdict::NotAvailable);
        assert!(sut.clusters.is_none() && sut.validation.is_empty());
        assert!(sut.deadline().caveats.iter().any(|k| k.contains("only the histogram was kept")));
    }
}

#[test]
fn validation_counts_of_a_stationary_series_fall_inside_their_predicted_intervals() {
    let (mut levels, mut hits) = (0, 0);
    for seed in 0..60 {
        let s = gpd_series(6000, 0.0, 7000 + seed);
        let sut = run(&s, 500.0, &[], seed);
        assert!(sut.validation.len() >= 3, "deadline and two first-half quantiles");
        for v in &sut.validation {
            levels += 1;
            hits += u32::from(v.inside);
            assert_eq!(v.inside, v.interval[0] <= v.observed as f64 && v.observed as f64 <= v.interval[1]);
        }
    }
    let rate = f64::from(hits) / f64::from(levels);
    assert!(rate >= 0.9, "{hits} of {levels} levels inside");
}

#[test]
fn too_few_exceedances_is_an_error_that_names_the_count() {
    let s = gpd_series(100, 0.0, 1);
    let err = analyse(Input::Series(&s), RATE, 1000.0, &[], &Options::default()).unwrap_err();
    assert!(matches!(err, TailError::TooFewExceedances { count: 20, needed: 30, .. }), "{err:?}");
    assert!(err.to_string().contains("20 exceedances"), "{err}");

    let s = gpd_series(5000, 0.0, 2);
    let high = Options { threshold: ThresholdRule::Fixed { threshold_us: 450.0 }, ..Options::default() };
    let err = analyse(Input::Series(&s), RATE, 1000.0, &[], &high).unwrap_err();
    let TailError::TooFewExceedances { count, .. } = err else { panic!("{err:?}") };
    assert!(err.to_string().contains(&format!("{count} exceedances")));
    assert!(count < 30);
}

#[test]
fn a_drifting_run_fails_stationarity_and_says_so_beside_every_figure() {
    let mut r = rng(3);
    let s: Vec<f64> = (0..8000).map(|i| 100.0 - if i < 4000 { 30.0 } else { 45.0 } * uniform(&mut r).ln()).collect();
    let sut = run(&s, 1000.0, &[150.0], 3);
    assert_eq!(sut.checks.stationarity.verdict, Verdict::Fail);
    for e in &sut.exceedance {
        assert!(e.caveats.iter().any(|k| k.contains("two halves")), "{:?}", e.caveats);
    }
    assert!(sut.quantiles.iter().all(|q| q.caveats.iter().any(|k| k.contains("two halves"))));
}

#[test]
fn a_tail_that_is_not_gpd_fails_the_fit_check() {
    // An exponential body with a narrow spike of 3 % near 600 µs: above the 95th percentile the
    // excesses are two humps, not a GPD.
    let mut r = rng(4);
    let s: Vec<f64> = (0..10_000)
        .map(|_| {
            if r.random::<f64>() < 0.03 { 600.0 + 5.0 * r.random::<f64>() } else { 100.0 - 30.0 * uniform(&mut r).ln() }
        })
        .collect();
    let sut = run(&s, 1000.0, &[], 4);
    assert_eq!(sut.checks.fit.verdict, Verdict::Fail, "{:?}", sut.checks.fit);
    assert!(sut.deadline().caveats.iter().any(|k| k.contains("fits the")));
}

#[test]
fn a_bounded_tail_puts_a_far_deadline_beyond_its_endpoint() {
    let s = gpd_series(20_000, -0.3, 6);
    let sut = run(&s, 1000.0, &[], 6);
    let d = sut.deadline();
    assert!(sut.shape.value < -0.15);
    assert_eq!(d.p_per_release, 0.0);
    assert!(d.interval[1] < 1e-6, "{d:?}");
    assert!(d.caveats.iter().any(|k| k.contains("endpoint")));
}

#[test]
fn a_bound_below_the_threshold_uses_the_counted_rate() {
    let s = gpd_series(10_000, 0.0, 8);
    let sut = run(&s, 1000.0, &[210.0], 8);
    let e = &sut.exceedance[1];
    assert_eq!(e.method, Method::Empirical);
    let counted = s.iter().filter(|&&x| x > 210.0).count() as f64 / s.len() as f64;
    assert_eq!(e.p_per_release, counted);
    assert!(inside(counted, e.interval));
    assert!(e.caveats.iter().any(|k| k.contains("below the")));
    assert_eq!(e.per_hour, counted * RATE);
}

#[test]
fn the_summary_is_a_few_lines_with_caveat_marks_beside_the_figures() {
    let s = gpd_series(30_000, 0.1, 10);
    let clean = summary("attitude", "release latency", &run(&s, 1000.0, &[2000.0], 10));
    let lines = clean.lines().count();
    assert!((4..=8).contains(&lines), "{clean}");
    assert!(clean.contains("deadline") && clean.contains("pWCET") && clean.contains("shape ξ"));

    let (b, _) = burst_series(20_000, 1);
    let report = run(&b, 3000.0, &[], 1);
    let flagged = summary("attitude", "release latency", &report);
    assert!((4..=8).contains(&flagged.lines().count()), "{flagged}");
    assert!(flagged.contains("independence FAIL"), "{flagged}");
    let deadline_line = flagged.lines().find(|l| l.contains("deadline")).unwrap();
    assert!(deadline_line.trim_end().ends_with(']') && deadline_line.contains(" [1"), "{deadline_line}");
    assert!(flagged.contains("[1] "), "{flagged}");
}

fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()), "{x} against {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).for_each(|(x, y)| assert_json_close(x, y));
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>());
            x.iter().zip(y).for_each(|((_, x), (_, y))| assert_json_close(x, y));
        }
        _ => assert_eq!(a, b),
    }
}

#[test]
fn the_report_round_trips_through_json() {
    let s = gpd_series(5000, 0.1, 12);
    let sut = run(&s, 1000.0, &[2000.0, 250.0], 12);
    let json = serde_json::to_string(&sut).unwrap();
    assert!(json.contains("\"threshold_stability\"") && json.contains("\"p_per_release\""));
    let back: TailReport = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may differ from the printed value in the last bit.
    assert_json_close(&serde_json::to_value(&back).unwrap(), &serde_json::to_value(&sut).unwrap());
    assert_eq!(back.deadline().caveats, sut.deadline().caveats);
}

#[test]
fn the_svg_draws_the_measured_and_fitted_curves_and_the_deadline() {
    let s = gpd_series(5000, 0.1, 13);
    let sut = run(&s, 1000.0, &[], 13);
    let out = svg(&sut, &empirical_exceedance(Input::Series(&s)).unwrap(), 1000.0);
    if let Ok(path) = std::env::var("TIMING_TAIL_SVG") {
        std::fs::write(path, &out).unwrap();
    }
    assert!(out.starts_with("<svg") && out.trim_end().ends_with("</svg>"));
    assert!(out.contains("deadline 1000 µs") && out.contains("measured") && out.contains("fitted tail"));
    assert!(out.matches("<polyline").count() >= 3, "measured, fitted, deadline");
    assert!(out.contains("<polygon"), "the confidence band");
}

#[test]
fn the_same_seed_gives_the_same_report() {
    let (b, _) = burst_series(10_000, 2);
    assert_eq!(run(&b, 3000.0, &[], 5), run(&b, 3000.0, &[], 5));
}

#[test]
fn invalid_requests_are_refused_before_any_work() {
    let s = gpd_series(1000, 0.0, 1);
    let bad = |o: Options, rate: f64, deadline: f64| analyse(Input::Series(&s), rate, deadline, &[], &o).unwrap_err();
    assert!(matches!(bad(Options { confidence: 1.0, ..Options::default() }, RATE, 1e3), TailError::Confidence { .. }));
    assert!(matches!(bad(Options::default(), 0.0, 1e3), TailError::ReleaseRate { .. }));
    assert!(matches!(bad(Options::default(), RATE, f64::NAN), TailError::Bound { .. }));
    assert!(matches!(
        bad(Options { quantile_levels: vec![0.0], ..Options::default() }, RATE, 1e3),
        TailError::QuantileLevel { .. }
    ));
    let nan = [1.0, f64::INFINITY];
    assert!(matches!(
        analyse(Input::Series(&nan), RATE, 1e3, &[], &Options::default()),
        Err(TailError::NonFinite { index: 1, .. })
    ));
}

//! Pinned results: the trajectory digest and the Table 4/5 figures of every canonical scenario
//! (set-point and helix, NTSMC and SMC, clean and disturbed, both boundary functions, with the
//! default configuration), and of the other derivative reading on the NTSMC.
//!
//! A change that moves any of them fails here until the goldens below are updated on purpose, in
//! the same commit, with the reason in its message. On a mismatch the test prints the whole table
//! as it now comes out, in this file's own form, to paste. The goldens were taken from a release
//! build and this test runs in debug in CI (and `.ci/run` runs it in release too): passing means
//! the two builds fly the same flights bit for bit.

use executive::{
    config::{BoundaryKind, Config, ControllerKind, DerivativeKind, ScenarioKind},
    plan::Plan,
    sim::{SimReport, simulate},
};

/// One canonical run and what it gives.
struct Golden {
    scenario: ScenarioKind,
    controller: ControllerKind,
    boundary: BoundaryKind,
    disturbed: bool,
    derivative: DerivativeKind,
    digest: &'static str,
    /// Set-point: settling x, y, z, total (s; `None`: never). Helix: RMSE x, y, z over the whole
    /// run, the same over t ≥ 5 s, maximum error over the whole run, the same over t ≥ 5 s (m).
    figures: &'static [Option<f64>],
}

/// Relative tolerance on the figures: far below the tables' printed precision, far above the
/// last-bit noise that a digest would already catch.
const TOLERANCE: f64 = 1e-9;

fn config(g: &Golden) -> Config {
    let mut c = Config::default();
    c.scenario.kind = g.scenario;
    c.position.controller = g.controller;
    c.position.boundary = g.boundary;
    c.disturbance.enabled = g.disturbed;
    c.attitude.derivative = g.derivative;
    c
}

fn figures(r: &SimReport) -> Vec<Option<f64>> {
    let m = &r.metrics;
    match m.settling_s {
        Some(s) => vec![s.x, s.y, s.z, s.total],
        None => [m.rmse_m, m.rmse_steady_m, m.max_err_m, m.max_err_steady_m]
            .iter()
            .flat_map(|v| {
                let v = v.expect("helix runs report errors");
                [Some(v.x), Some(v.y), Some(v.z)]
            })
            .collect(),
    }
}

fn close(a: Option<f64>, b: Option<f64>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= TOLERANCE * a.abs().max(b.abs()).max(1.0),
        (None, None) => true,
        _ => false,
    }
}

/// `g` with the values `r` gives, in this file's source form.
fn source_line(g: &Golden, r: &SimReport) -> String {
    let v: Vec<String> = figures(r).iter().map(|f| f.map_or_else(|| "None".to_owned(), |f| format!("Some({f:?})"))).collect();
    format!(
        "    Golden {{ scenario: {:?}, controller: {:?}, boundary: {:?}, disturbed: {}, derivative: {:?}, digest: \"{}\", figures: &[{}] }},",
        g.scenario,
        g.controller,
        g.boundary,
        g.disturbed,
        g.derivative,
        r.trajectory_digest,
        v.join(", ")
    )
}

#[test]
fn every_canonical_scenario_flies_its_pinned_trajectory_and_figures() {
    let mut moved = Vec::new();
    let mut now = Vec::new();
    for g in GOLDENS {
        let r = simulate(&Plan::new(config(g)).expect("a canonical scenario is valid"), false).report;
        now.push(source_line(g, &r));
        let got = figures(&r);
        let figures_hold = got.len() == g.figures.len() && got.iter().zip(g.figures).all(|(a, b)| close(*a, *b));
        if r.trajectory_digest != g.digest || !figures_hold {
            moved.push(format!("{:?} {:?} {:?} disturbed={} derivative={:?}", g.scenario, g.controller, g.boundary, g.disturbed, g.derivative));
        }
    }
    assert!(
        moved.is_empty(),
        "{} of {} pinned results moved: {moved:#?}\nIf that is deliberate, replace GOLDENS with:\n{}",
        moved.len(),
        GOLDENS.len(),
        now.join("\n")
    );
}

#[test]
fn the_cli_flies_the_pinned_trajectory_too() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_executive"))
        .args(["sim", "--scenario", "helix", "--disturbance", "--json"])
        .output()
        .expect("the executive runs");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let g = GOLDENS
        .iter()
        .find(|g| {
            (g.scenario, g.controller, g.boundary, g.disturbed, g.derivative)
                == (ScenarioKind::Helix, ControllerKind::Ntsmc, BoundaryKind::Saturation, true, DerivativeKind::Error)
        })
        .expect("the default disturbed helix is pinned");
    assert_eq!(v["trajectory_digest"], g.digest);
}

use BoundaryKind::{Saturation, Sigmoid};
use ControllerKind::{Ntsmc, Smc};
use DerivativeKind::{Error, Measurement};
use ScenarioKind::{Helix, Setpoint};

#[rustfmt::skip]
const GOLDENS: &[Golden] = &[
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Error, digest: "c40d6015f0625f40101ed73d8216e62f8695efc12397af239246367ad6ccc282", figures: &[Some(6.114), Some(6.111), Some(2.636), Some(6.114)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "42a277bbffb2127e5de738478648b8060d802ad912628a871caee4bb77e6e7a5", figures: &[Some(6.1000000000000005), Some(6.089), Some(2.645), Some(6.1000000000000005)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: true, derivative: Error, digest: "f911b454e3f93f97d00ad748676a30ca089e7f898c85db2599d70b07c5078bb7", figures: &[Some(5.679), Some(6.361), Some(2.648), Some(6.361)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "1c55f9a5a985bf74a3443ac8a7400cebe376a05a19ffce92aefce97584d64e0c", figures: &[Some(5.7410000000000005), Some(6.195), Some(2.654), Some(6.195)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Saturation, disturbed: false, derivative: Error, digest: "8bf636883fdae28fdadd9f22d363be2b00247f942ae01d35234d85c0b56b1209", figures: &[Some(6.426), Some(6.441), Some(2.81), Some(6.441)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "cba4718e7f8e0413c403ac300542f831466735bb3ad5e88ff36772ebb529ef3c", figures: &[Some(6.43), Some(6.484), Some(2.814), Some(6.484)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Saturation, disturbed: true, derivative: Error, digest: "dacbd767767df50056a8de8ea660748306e9b31982aaa60085ee2c948080c6fd", figures: &[Some(6.391), Some(6.68), Some(2.813), Some(6.68)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "b33df6d38a42423b329618b1a264d20c364224134c5f8fad1469cd2937e26f5a", figures: &[Some(6.3020000000000005), Some(6.854), Some(2.821), Some(6.854)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Error, digest: "185b421edcfd45926224acc7a09e0126aeb8fa28e959469ba9ac76ce18854a68", figures: &[Some(0.13155216795613286), Some(0.0711920310232608), Some(0.056093201418540274), Some(0.08622140749285896), Some(0.07260124187203665), Some(0.003782924810378474), Some(0.5888874480101218), Some(0.13170507095573103), Some(0.4379427790852633), Some(0.1633182276143914), Some(0.13170507095573103), Some(0.007843213345744005)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "82c297d9066f2945ef6fe86ed5767f97b1240e95d50d62f08f06b4145e83c81c", figures: &[Some(0.12224664437469204), Some(0.01995962547334317), Some(0.056099400908149244), Some(0.06500620182550453), Some(0.014825833396790453), Some(0.0025968389072178384), Some(0.5914722893845901), Some(0.07804031800578026), Some(0.4381075682770412), Some(0.11183779277900568), Some(0.025255615504831352), Some(0.006199158734965238)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: true, derivative: Error, digest: "bedcc1195ebe23d00a21357ea26607083ebe38c2bf811f4c26e90cb23fc90f93", figures: &[Some(0.13365096102274832), Some(0.0828786412173916), Some(0.056769451938110393), Some(0.08953624501519909), Some(0.08408751433438756), Some(0.005261140445859912), Some(0.5832579292215283), Some(0.21297318878171212), Some(0.4387022105813091), Some(0.19962030929240138), Some(0.21297318878171212), Some(0.01318419719344277)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "c2014e0105b89b65b68aab550ffcf09fcb44e32cc17b50395c0d3adec2cee40b", figures: &[Some(0.11986277068555376), Some(0.0373651438508307), Some(0.056893075554403), Some(0.06233433364355348), Some(0.0336031155888016), Some(0.005303660720085178), Some(0.5853155374722714), Some(0.10350413948905035), Some(0.43892347912545704), Some(0.14652433056205183), Some(0.096150671176492), Some(0.014747149989426944)] },
    Golden { scenario: Helix, controller: Smc, boundary: Saturation, disturbed: false, derivative: Error, digest: "bd0ccf002e8dfa9b70ee137405e4070cd198fedc3542e6b123e59d77a063fe3d", figures: &[Some(0.12636515553596933), Some(0.06944746997619669), Some(0.05577944732924563), Some(0.08134789786111335), Some(0.07018447476639812), Some(0.0010687114245097166), Some(0.575502491722463), Some(0.13289705572812693), Some(0.42263769035379806), Some(0.16001363756819664), Some(0.1328868572521018), Some(0.0020519264822134176)] },
    Golden { scenario: Helix, controller: Smc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "f8d0c9ce99b9e3db6d4d3f227c00fe94f417764487e59f2eafa13adbfbd93141", figures: &[Some(0.12712551328548166), Some(0.0654174865709127), Some(0.055861633052454306), Some(0.08085779184064061), Some(0.06671509520671502), Some(0.002416864606073101), Some(0.578139120185505), Some(0.12414191618577841), Some(0.4228875404343233), Some(0.15606419330155985), Some(0.12414191618577841), Some(0.00460345175006438)] },
    Golden { scenario: Helix, controller: Smc, boundary: Saturation, disturbed: true, derivative: Error, digest: "150c91f2b36a37589cd72f6e9d14674efa2aad374cbeeeb16f2982d599730c0f", figures: &[Some(0.1281613344438607), Some(0.07604697637810466), Some(0.05626551457370544), Some(0.08496129888353056), Some(0.07481990198992837), Some(0.0017823397590522047), Some(0.570252714436744), Some(0.17356957004397439), Some(0.42290369814302625), Some(0.19887305600817096), Some(0.17356957004397439), Some(0.004449939423487592)] },
    Golden { scenario: Helix, controller: Smc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "e81fdfa2ccbf96282d1c5b139f8d02b863e50ef41a11e2b483c2e15207f98c35", figures: &[Some(0.1262059292738612), Some(0.06801799210437376), Some(0.05633312017420385), Some(0.08000484226648169), Some(0.066710368342234), Some(0.003255240935257426), Some(0.5728845216488914), Some(0.15999203507716087), Some(0.4232323366585301), Some(0.18658475883693004), Some(0.1474996954283827), Some(0.009028073298592787)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Measurement, digest: "68d902fd3082df13ada66b997800764df3cd90b4955d1a84cdf6fb6ebb5e4ef8", figures: &[Some(6.1450000000000005), Some(6.136), Some(2.638), Some(6.1450000000000005)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Measurement, digest: "d6b5ba8d1ca99c1a66de49f6a700fffa2cad3951d895e05fd04eaa54df089f76", figures: &[Some(0.17317668300929856), Some(0.10580057492848238), Some(0.05648291619935746), Some(0.1495246771366715), Some(0.10767256700809101), Some(0.007679346451449884), Some(0.5816105347072799), Some(0.20230695626614303), Some(0.4379421757084904), Some(0.2883838592278445), Some(0.20230695626614303), Some(0.014967013172579868)] },
];

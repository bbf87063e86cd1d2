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
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Error, digest: "a741b443313a4fc129019823f1059cc4ed8585866044389cb4d10e3ffe7a3093", figures: &[Some(6.1080000000000005), Some(6.107), Some(2.636), Some(6.1080000000000005)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "de1502c8958a17be56718d646a3d5da4742eb7c1d0206d39401baa33c84cf4cb", figures: &[Some(6.099), Some(6.089), Some(2.645), Some(6.099)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: true, derivative: Error, digest: "b593d3ea728b059cde67e21e9421671c71245abcdeb5fbc74ec7f15f79632f3c", figures: &[Some(5.681), Some(6.363), Some(2.649), Some(6.363)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "f54dd973e42268ca79d4e32a1490effbce7e208eb2541a1646c80836b3e27f15", figures: &[Some(5.74), Some(6.1930000000000005), Some(2.654), Some(6.1930000000000005)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Saturation, disturbed: false, derivative: Error, digest: "7f9826492e77a7e21d5491e5baee9273be2a0370473cca08868a4a39693a0c9c", figures: &[Some(6.4270000000000005), Some(6.444), Some(2.81), Some(6.444)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "be722c7e61e65e5667357d6bdb9b41a193a2ee3c395b591788a54603585eb1c7", figures: &[Some(6.423), Some(6.482), Some(2.814), Some(6.482)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Saturation, disturbed: true, derivative: Error, digest: "06b3d2767e052e37965c9424300f935378bcf1d33d5dab23a4b4a46a9b7ac76e", figures: &[Some(6.392), Some(6.684), Some(2.813), Some(6.684)] },
    Golden { scenario: Setpoint, controller: Smc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "6c47097a08f6764ff486ad986fc888a3b51ccda2e697b3747eecfe1cca38a5af", figures: &[Some(6.3020000000000005), Some(6.852), Some(2.821), Some(6.852)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Error, digest: "28bfcec7bd9c1fc4c63c34a16f71ca3cb158a628056e0be6a1a74e221fa3446b", figures: &[Some(0.13158415378989516), Some(0.07132238179211496), Some(0.056144754722179634), Some(0.08633271348573283), Some(0.072728594452927), Some(0.003804675056861481), Some(0.5888977007430662), Some(0.13191145957180606), Some(0.4383008148403334), Some(0.16359657305516628), Some(0.13191145957180606), Some(0.007877713833750022)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "8f46993b1b665e36a7a881c5ca536d13ca305be791b0ae0d192fe2e3cb656cd6", figures: &[Some(0.12226882534446744), Some(0.01999670737402729), Some(0.056149254353157235), Some(0.06506046067157692), Some(0.01483205906739797), Some(0.002605934754682021), Some(0.5914780489641034), Some(0.07805001382392751), Some(0.4384653166706772), Some(0.1120451493380264), Some(0.025362752475097006), Some(0.006219630540535093)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: true, derivative: Error, digest: "a5fd317fe1df2b53ec974a7c59e376032d7764ec5d3f895afe6250d6ff218b83", figures: &[Some(0.13373067437761474), Some(0.08294552054069888), Some(0.05682242711066061), Some(0.0897017696610218), Some(0.08413908332884715), Some(0.005283619721245226), Some(0.5832558420089375), Some(0.21269832638343675), Some(0.439067062728967), Some(0.19980513064455274), Some(0.21269832638343675), Some(0.013251518682924512)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "d1abe3c54037bb44965a41ec78a3a6a6eea0aab9151e44edc76665de7494a9a5", figures: &[Some(0.1200133523254856), Some(0.037390956657029545), Some(0.056945000137956815), Some(0.06266866961937408), Some(0.0336317569200855), Some(0.005321458581387414), Some(0.585315561742995), Some(0.10348791089496556), Some(0.43928878662541704), Some(0.14721943854474517), Some(0.09644238433179203), Some(0.014785522175435162)] },
    Golden { scenario: Helix, controller: Smc, boundary: Saturation, disturbed: false, derivative: Error, digest: "2d5c2a50cb44549898424659ac4777cfcd02c95b51fe67440df0197fe7493eef", figures: &[Some(0.12625441803559065), Some(0.06956463498513406), Some(0.0558265447381276), Some(0.08143728635911227), Some(0.0702938302723171), Some(0.0010741081959206433), Some(0.5755358699951115), Some(0.1331322363054297), Some(0.42298313031913265), Some(0.16025963385748865), Some(0.1331322363054297), Some(0.002060116021958436)] },
    Golden { scenario: Helix, controller: Smc, boundary: Sigmoid, disturbed: false, derivative: Error, digest: "9ca04941de266b98afae9d0485969f39010816ff1f5b6d52bd17efd4c41a06d4", figures: &[Some(0.1271069974384912), Some(0.06558471318498733), Some(0.05590815894001675), Some(0.08087017496652957), Some(0.06690554857543644), Some(0.0024371610329369433), Some(0.5781816543876342), Some(0.12484200402541967), Some(0.42323254113996683), Some(0.1564993000312791), Some(0.12484200402541967), Some(0.004645210409378819)] },
    Golden { scenario: Helix, controller: Smc, boundary: Saturation, disturbed: true, derivative: Error, digest: "78e4ac8009fd7fad3a903a82d7f4c799ed00f29705a1c9db71c54ce1356840ec", figures: &[Some(0.12827530406667378), Some(0.07616566657855188), Some(0.05631409571518786), Some(0.08509360925103819), Some(0.07493792671053573), Some(0.0017934761919470477), Some(0.5703747653324668), Some(0.1743441245188951), Some(0.4232544156545055), Some(0.1987744218914982), Some(0.1743441245188951), Some(0.004481373145019063)] },
    Golden { scenario: Helix, controller: Smc, boundary: Sigmoid, disturbed: true, derivative: Error, digest: "71f4e1d4f49752ab97b54b1467c9b6047069f34de17269338f2e924150a5978d", figures: &[Some(0.12649309240461953), Some(0.06795601148487461), Some(0.05636545038519362), Some(0.0805445066417478), Some(0.06673067488145122), Some(0.0032717272492551967), Some(0.5729099581871626), Some(0.15863928303470887), Some(0.4235832440520171), Some(0.18633911204914377), Some(0.14684749459533758), Some(0.009091026692308546)] },
    Golden { scenario: Setpoint, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Measurement, digest: "ae518f970cb88d6d9a49da6d82dc96a9a0625b36821263486ad7a698e6a41c0e", figures: &[Some(6.139), Some(6.131), Some(2.638), Some(6.139)] },
    Golden { scenario: Helix, controller: Ntsmc, boundary: Saturation, disturbed: false, derivative: Measurement, digest: "7e6d491d5f57f9ca91c2b81e853dd8fc8725ed5d636c0712f49ca00e975bf86d", figures: &[Some(0.17340192750940317), Some(0.10595356000419824), Some(0.056538365055810565), Some(0.1498603128581135), Some(0.10781550852127197), Some(0.007722550584347182), Some(0.5816293211748853), Some(0.2026551782613204), Some(0.4383001989933766), Some(0.2892706323206664), Some(0.2026551782613204), Some(0.015042817362441951)] },
];

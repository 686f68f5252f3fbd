//! The withheld-effect proof suite (sim-to-real.md §3): "field" data from a *different* twin
//! configuration (the `truth` cache: another packing seed and a 22 mm instead of 20 mm base
//! radius, so the diagnosis never sees its own model), with one effect injected at a
//! magnitude drawn from its prior, or none, or an effect outside the library, plus field
//! noise and PLC quantisation. The diagnoser gets the numbers only.
//!
//! Scores: first-named accuracy for single in-library effects (strict: an "attributed"
//! verdict naming it first; "within the named equally-good group"; and over the trials whose
//! injected gap no other library effect reproduces within the noise), false attributions on
//! nulls, "unexplained" on out-of-library cases, magnitude error and profile-interval
//! coverage, held-out shrinkage, and leave-one-effect-out (injected effect removed from the
//! library: confident hand-overs, split by whether the remaining library holds an exact alias
//! of the removed column). `--format confusion` adds the confusion tables.
//!
//! With `--aux-rows` every campaign also carries a standstill row and a tow row at
//! [`AUX_TOW_SPEED_KMH`] (shovel lifted), on which the injected effect acts physically (offset on
//! both, rolling resistance on tow, gain on tow only through rolling resistance, soil effects
//! not at all) with sensor noise only. Their noise comes from a separate random stream, so
//! with and without the option the trials see the same digging data and magnitudes.

use super::candidates::Effect;
use super::diagnose::{diagnose, Options, Verdict};
use super::emulator::{aux_plc_draught, Emulator, Magnitudes};
use super::field::{FieldPoint, PointKind};
use super::linalg::{quantise_n, Rng};
use super::Result;
use crate::stats::median;
use serde::Serialize;

/// What a trial injects.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "effect")]
pub enum Injection {
    /// Nothing.
    Null,
    /// One library effect.
    Single(Effect),
    /// One library effect, removed from the diagnoser's library.
    LeaveOut(Effect),
    /// Draught bump ∝ (f − f̄)(v − v̄): an interaction no library column has.
    Interaction,
    /// A cohesion patch over runs 4–6 in run order (a soil zone the harvester crossed).
    CohesionPatch,
}

impl Injection {
    /// Label.
    pub fn label(&self) -> String {
        match self {
            Injection::Null => "null".into(),
            Injection::Single(e) => e.name().into(),
            Injection::LeaveOut(e) => format!("leave-out {}", e.name()),
            Injection::Interaction => "out-of-library: f×v interaction".into(),
            Injection::CohesionPatch => "out-of-library: cohesion patch by run order".into(),
        }
    }
}

/// Settings of the suite.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteOptions {
    /// Trials per case.
    pub trials: usize,
    /// Seed.
    pub seed: u64,
    /// True field noise, fraction of draught (1 SD).
    pub noise_frac: f64,
    /// Diagnosis options (the assumed noise is the diagnoser's, not the truth's).
    pub diagnosis: Options,
    /// Every campaign also carries one standstill and one tow row (`--aux-rows`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub aux_rows: bool,
}

/// Speed of the synthetic tow row, km/h (a typical digging speed: rolling resistance does
/// not depend on it in the model, so any driven speed measures it).
pub const AUX_TOW_SPEED_KMH: f64 = 2.0;

/// Mixed into the suite seed for the auxiliary rows' noise stream.
const AUX_STREAM: u64 = 0x5eed_a0c5_0000_0001;

/// One trial's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct Trial {
    /// Injection.
    pub injection: Injection,
    /// Injected magnitude (natural parameter; 0 for null / out-of-library).
    pub injected: f64,
    /// Verdict.
    pub verdict: Verdict,
    /// Effects named.
    pub chosen: Vec<Effect>,
    /// Equally-good alternatives named.
    pub equally_good: Vec<Effect>,
    /// The diagnosis called its attribution confident.
    pub confident: bool,
    /// Magnitude estimated for the injected effect (if named).
    pub estimated: Option<f64>,
    /// Whether the injected value lies in the single-effect 95 % profile interval.
    pub covered: Option<bool>,
    /// Fraction of the held-out gap removed (if a model was reported).
    pub shrinkage: Option<f64>,
    /// The noise-free injected gap exceeds the diagnoser's 99 % noise limit (GLS χ²): an
    /// effect below it cannot be named by any method, so accuracy is scored on these.
    pub detectable: bool,
    /// The noise-free injected gap cannot be reproduced by any *other* library effect
    /// within the same 99 % noise limit (on the twin's columns): only then can a method
    /// name the injected effect rather than a group.
    pub distinguishable: bool,
    /// Library effects (of the diagnoser's library) whose column is the injected one's up
    /// to scale on this design (|cos| ≥ 0.999): no steady-mean method can tell them apart.
    pub aliases: Vec<Effect>,
    /// χ² of the twin as is on the trial's data (the diagnosis's significance statistic).
    pub chi2_null: f64,
    /// χ² of the noise-free injected gap alone (its non-centrality; `detectable` compares
    /// it with the 99 % limit).
    pub chi2_injected: f64,
}

/// Scores of one case.
#[derive(Clone, Debug, Serialize)]
pub struct CaseScore {
    /// Case.
    pub case: String,
    /// Trials.
    pub trials: usize,
    /// Verdict counts: none, attributed, unexplained.
    pub none: usize,
    /// Attributed.
    pub attributed: usize,
    /// Unexplained.
    pub unexplained: usize,
    /// Trials whose injected gap is detectable.
    pub detectable: usize,
    /// Injected effect named first.
    pub named_first: usize,
    /// Injected effect among the named group (chosen + equally good).
    pub in_group: usize,
    /// Attributed to a wrong effect with confidence (the diagnosis's `confident`).
    pub confident_wrong: usize,
    /// Median relative magnitude error when named first.
    pub median_rel_error: Option<f64>,
    /// Profile-interval coverage of the injected magnitude.
    pub coverage: Option<f64>,
    /// Median fraction of the held-out gap removed, when attributed.
    pub median_shrinkage: Option<f64>,
    /// Most frequent first-named effects.
    pub named: Vec<(String, usize)>,
}

/// The suite's scores.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteScores {
    /// Options.
    pub options: SuiteOptions,
    /// Per case.
    pub cases: Vec<CaseScore>,
    /// Single in-library effects (steady-identifiable), detectable trials: injected effect
    /// named first.
    pub single_named_first: f64,
    /// Share of single in-library trials whose injected gap is detectable.
    pub single_detectable: f64,
    /// … or within the named equally-good group.
    pub single_in_group: f64,
    /// Share of the detectable single trials whose injected gap no other library effect
    /// reproduces within the noise (see [`Trial::distinguishable`]).
    pub single_distinguishable: f64,
    /// Named first over the detectable *and* distinguishable single trials.
    pub single_named_first_distinguishable: f64,
    /// Null cases attributed to an effect.
    pub null_false_attribution: f64,
    /// Out-of-library cases reported "unexplained".
    pub out_of_library_unexplained: f64,
    /// Out-of-library cases confidently attributed to one effect.
    pub out_of_library_confident: f64,
    /// Leave-one-effect-out: confident wrong attributions.
    pub leave_out_confident_wrong: f64,
    /// … over leave-outs whose remaining library holds an exact alias of the left-out
    /// column (no steady-mean method can avoid naming it), and over the others.
    pub leave_out_confident_wrong_aliased: f64,
    /// … over leave-outs without such an alias.
    pub leave_out_confident_wrong_unaliased: f64,
    /// Median held-out shrinkage over attributed single in-library trials.
    pub median_shrinkage: f64,
    /// Median relative magnitude error over single in-library trials named first.
    pub median_rel_error: f64,
    /// Baseline difference truth − twin (the configurations' own gap), % of draught, RMS.
    pub configuration_gap_pct: f64,
    /// Truth columns borrowed from the twin (truth set incomplete).
    pub borrowed_columns: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Every trial (JSON only).
    pub trials: Vec<Trial>,
}

/// Generates one trial's "field" data from the truth emulator; with `aux`, one standstill row
/// and one tow row follow the digging points (their noise drawn from `aux`, so the digging
/// data do not depend on whether they are there).
pub fn synthesise(
    truth: &Emulator,
    twin: &Emulator,
    inj: Injection,
    rng: &mut Rng,
    noise: f64,
    aux: Option<&mut Rng>,
) -> (Vec<FieldPoint>, f64) {
    let mut m = Magnitudes::default();
    let mut injected = 0.0;
    let e = match inj {
        Injection::Single(e) | Injection::LeaveOut(e) => Some(e),
        _ => None,
    };
    if let Some(e) = e {
        let (lo, hi, signed) = e.injection_range();
        injected = rng.range(lo, hi) * if signed { rng.sign() } else { 1.0 };
        e.set(&mut m, injected);
    }
    let pts: Vec<usize> = twin
        .points
        .iter()
        .filter_map(|p| truth.index(p.frequency_hz, p.speed_kmh))
        .collect();
    let n = pts.len() as f64;
    let fm = pts
        .iter()
        .map(|&i| truth.points[i].frequency_hz)
        .sum::<f64>()
        / n;
    let vm = pts.iter().map(|&i| truth.points[i].speed_kmh).sum::<f64>() / n;
    let fs = (pts
        .iter()
        .map(|&i| (truth.points[i].frequency_hz - fm).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let vs = (pts
        .iter()
        .map(|&i| (truth.points[i].speed_kmh - vm).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let bump = rng.range(0.06, 0.12) * rng.sign();
    let patch = rng.range(0.3, 0.6);
    let mut out: Vec<FieldPoint> = pts
        .iter()
        .enumerate()
        .map(|(k, &i)| {
            let p = &truth.points[i];
            let mut y = truth.plc_draught(i, &m);
            match inj {
                Injection::Interaction => {
                    y += bump * p.base_n * (p.frequency_hz - fm) / fs.max(1e-9)
                        * (p.speed_kmh - vm)
                        / vs.max(1e-9);
                }
                Injection::CohesionPatch if (3..6).contains(&k) => {
                    y += patch * p.d_strength;
                }
                _ => {}
            }
            y *= 1.0 + noise * rng.normal();
            FieldPoint {
                frequency_hz: p.frequency_hz,
                speed_kmh: p.speed_kmh,
                draught_n: quantise_n(y, 10.0),
                drawbar_kw: None,
                order: k,
                kind: PointKind::Dig,
            }
        })
        .collect();
    if let Some(arng) = aux {
        for (kind, v) in [
            (PointKind::Standstill, 0.0),
            (PointKind::Tow, AUX_TOW_SPEED_KMH),
        ] {
            let y = aux_plc_draught(kind, &m) + super::diagnose::AUX_SENSOR_SD_N * arng.normal();
            out.push(FieldPoint {
                frequency_hz: 0.0,
                speed_kmh: v,
                draught_n: quantise_n(y, 10.0),
                drawbar_kw: None,
                order: out.len(),
                kind,
            });
        }
    }
    (out, injected)
}

/// Runs one trial (`aux`: the auxiliary rows' noise stream, used when `opt.aux_rows`).
pub fn trial(
    truth: &Emulator,
    twin: &Emulator,
    inj: Injection,
    rng: &mut Rng,
    aux: &mut Rng,
    opt: &SuiteOptions,
) -> Result<Trial> {
    let (field, injected) = synthesise(
        truth,
        twin,
        inj,
        rng,
        opt.noise_frac,
        opt.aux_rows.then_some(aux),
    );
    // Noise-free gap of the injected effect alone, for detectability.
    let mut m0 = Magnitudes::default();
    if let Injection::Single(e) | Injection::LeaveOut(e) = inj {
        e.set(&mut m0, injected);
    }
    let mut dopt = opt.diagnosis.clone();
    if let Injection::LeaveOut(e) = inj {
        dopt.library.retain(|x| *x != e);
    }
    let d = diagnose(&field, twin, &dopt)?;
    let target = match inj {
        Injection::Single(e) => Some(e),
        _ => None,
    };
    let delta: Vec<f64> = d
        .points
        .iter()
        .map(|o| {
            if o.kind.is_aux() {
                // The twin reads 0 N there; the effect's reading is exact.
                return aux_plc_draught(o.kind, &m0);
            }
            let j = truth
                .index(o.frequency_hz, o.speed_kmh)
                .expect("same points");
            truth.plc_draught(j, &m0) - truth.points[j].base_n
        })
        .collect();
    let all: Vec<usize> = (0..d.points.len()).collect();
    let chi2_inj: f64 = super::diagnose::whiten(&d.points, &all, std::slice::from_ref(&delta))[0]
        .iter()
        .map(|z| z * z)
        .sum();
    let q99 = super::linalg::chi2_quantile(d.points.len() as f64, 0.99);
    let detectable = chi2_inj > q99;
    // Other library effects against the injected gap: best bounded fit of each one's twin
    // column to the noise-free gap, whitened as in the diagnosis.
    let (mut distinguishable, mut aliases) = (true, Vec::new());
    if let Injection::Single(e) | Injection::LeaveOut(e) = inj {
        let col = |x: Effect| -> Vec<f64> { d.points.iter().map(|o| o.column(twin, x)).collect() };
        let own = super::diagnose::whiten(&d.points, &all, &[col(e)])
            .pop()
            .unwrap_or_default();
        let dw = super::diagnose::whiten(&d.points, &all, std::slice::from_ref(&delta))
            .pop()
            .unwrap_or_default();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        for &x in dopt
            .library
            .iter()
            .filter(|x| **x != e && x.steady_identifiable())
        {
            let c = super::diagnose::whiten(&d.points, &all, &[col(x)])
                .pop()
                .unwrap_or_default();
            let (nc, no) = (norm(&c), norm(&own));
            if nc > 1e-9 && no > 1e-9 {
                let cos = c.iter().zip(&own).map(|(a, b)| a * b).sum::<f64>() / (nc * no);
                if cos.abs() >= 0.999 {
                    aliases.push(x);
                }
            }
            let fit = super::linalg::bounded_lsq(
                std::slice::from_ref(&c),
                &dw,
                &vec![1.0; dw.len()],
                &[x.bounds()],
            );
            if fit.chi2 <= q99 {
                distinguishable = false;
            }
        }
    }
    let estimated = target
        .filter(|e| d.chosen.contains(e))
        .map(|e| e.get(&d.magnitudes));
    let covered = target.and_then(|e| {
        d.identifiability
            .profiles
            .iter()
            .find(|p| p.effect == e)
            .map(|p| injected >= p.interval.0 - 1e-12 && injected <= p.interval.1 + 1e-12)
    });
    Ok(Trial {
        chi2_null: d.breakdown.chi2_null,
        chi2_injected: chi2_inj,
        injection: inj,
        injected,
        verdict: d.verdict,
        chosen: d.chosen.clone(),
        equally_good: d.equally_good.clone(),
        confident: d.confident,
        distinguishable,
        aliases,
        estimated,
        covered,
        detectable,
        shrinkage: (d.verdict == Verdict::Attributed)
            .then(|| d.shrinkage.as_ref().map(|s| s.fraction_removed.0))
            .flatten(),
    })
}

/// Runs the suite.
pub fn run_suite(truth: &Emulator, twin: &Emulator, opt: &SuiteOptions) -> Result<SuiteScores> {
    let t0 = std::time::Instant::now();
    let mut rng = Rng::new(opt.seed);
    let mut aux_rng = Rng::new(opt.seed ^ AUX_STREAM);
    let lib: Vec<Effect> = opt.diagnosis.library.clone();
    let mut cases = vec![Injection::Null];
    cases.extend(lib.iter().map(|&e| Injection::Single(e)));
    cases.push(Injection::Interaction);
    cases.push(Injection::CohesionPatch);
    cases.extend(
        lib.iter()
            .filter(|e| e.steady_identifiable())
            .map(|&e| Injection::LeaveOut(e)),
    );
    let mut scores = Vec::new();
    let mut all: Vec<Trial> = Vec::new();
    for inj in cases {
        let mut ts = Vec::new();
        for _ in 0..opt.trials {
            ts.push(trial(truth, twin, inj, &mut rng, &mut aux_rng, opt)?);
        }
        scores.push(score_case(&inj, &ts));
        all.extend(ts);
    }
    let frac = |f: &dyn Fn(&Trial) -> bool, sel: &dyn Fn(&Trial) -> bool| -> f64 {
        let s: Vec<&Trial> = all.iter().filter(|t| sel(t)).collect();
        s.iter().filter(|t| f(t)).count() as f64 / s.len().max(1) as f64
    };
    let single = |t: &Trial| {
        matches!(t.injection, Injection::Single(e) if e.steady_identifiable()) && t.detectable
    };
    let ool = |t: &Trial| {
        matches!(
            t.injection,
            Injection::Interaction | Injection::CohesionPatch
        )
    };
    let confident = |t: &Trial| t.verdict == Verdict::Attributed && t.confident;
    let named_first =
        |t: &Trial| t.verdict == Verdict::Attributed && t.chosen.first() == target(t).as_ref();
    let mut sh: Vec<f64> = all
        .iter()
        .filter(|t| single(t))
        .filter_map(|t| t.shrinkage)
        .collect();
    let mut re: Vec<f64> = all
        .iter()
        .filter(|t| single(t))
        .filter_map(|t| t.estimated.map(|e| ((e - t.injected) / t.injected).abs()))
        .collect();
    let cfg_gap = {
        let v: Vec<f64> = twin
            .points
            .iter()
            .filter_map(|p| {
                truth
                    .index(p.frequency_hz, p.speed_kmh)
                    .map(|j| (truth.points[j].base_n - p.base_n) / p.base_n)
            })
            .collect();
        100.0 * (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
    };
    Ok(SuiteScores {
        options: opt.clone(),
        single_detectable: frac(
            &|t| t.detectable,
            &|t| matches!(t.injection, Injection::Single(e) if e.steady_identifiable()),
        ),
        single_named_first: frac(&named_first, &single),
        single_in_group: frac(
            &|t| t.verdict == Verdict::Attributed && in_group(t),
            &single,
        ),
        single_distinguishable: frac(&|t| t.distinguishable, &single),
        single_named_first_distinguishable: frac(&named_first, &|t| single(t) && t.distinguishable),
        null_false_attribution: frac(&|t| t.verdict == Verdict::Attributed, &|t| {
            t.injection == Injection::Null
        }),
        out_of_library_unexplained: frac(&|t| t.verdict == Verdict::Unexplained, &ool),
        out_of_library_confident: frac(&confident, &ool),
        leave_out_confident_wrong: frac(&confident, &|t| {
            matches!(t.injection, Injection::LeaveOut(_))
        }),
        leave_out_confident_wrong_aliased: frac(&confident, &|t| {
            matches!(t.injection, Injection::LeaveOut(_)) && !t.aliases.is_empty()
        }),
        leave_out_confident_wrong_unaliased: frac(&confident, &|t| {
            matches!(t.injection, Injection::LeaveOut(_)) && t.aliases.is_empty()
        }),
        median_shrinkage: median(&mut sh).unwrap_or(f64::NAN),
        median_rel_error: median(&mut re).unwrap_or(f64::NAN),
        configuration_gap_pct: cfg_gap,
        borrowed_columns: truth.borrowed.len(),
        cases: scores,
        wall_s: t0.elapsed().as_secs_f64(),
        trials: all,
    })
}

fn target(t: &Trial) -> Option<Effect> {
    match t.injection {
        Injection::Single(e) => Some(e),
        _ => None,
    }
}

fn in_group(t: &Trial) -> bool {
    target(t).is_some_and(|e| t.chosen.contains(&e) || t.equally_good.contains(&e))
}

fn score_case(inj: &Injection, ts: &[Trial]) -> CaseScore {
    let count = |v: Verdict| ts.iter().filter(|t| t.verdict == v).count();
    let tgt = match inj {
        Injection::Single(e) => Some(*e),
        _ => None,
    };
    let mut named: Vec<(String, usize)> = Vec::new();
    for t in ts {
        let k = match t.chosen.first() {
            Some(e) if t.verdict == Verdict::Attributed => e.name().to_string(),
            _ => format!("{:?}", t.verdict).to_lowercase(),
        };
        match named.iter_mut().find(|(n, _)| *n == k) {
            Some(x) => x.1 += 1,
            None => named.push((k, 1)),
        }
    }
    named.sort_by_key(|e| std::cmp::Reverse(e.1));
    let mut re: Vec<f64> = ts
        .iter()
        .filter(|t| tgt.is_some() && t.chosen.first() == tgt.as_ref())
        .filter_map(|t| t.estimated.map(|e| ((e - t.injected) / t.injected).abs()))
        .collect();
    let cov: Vec<bool> = ts.iter().filter_map(|t| t.covered).collect();
    let mut sh: Vec<f64> = ts.iter().filter_map(|t| t.shrinkage).collect();
    CaseScore {
        case: inj.label(),
        trials: ts.len(),
        none: count(Verdict::None),
        attributed: count(Verdict::Attributed),
        unexplained: count(Verdict::Unexplained),
        detectable: ts.iter().filter(|t| t.detectable).count(),
        named_first: ts
            .iter()
            .filter(|t| {
                tgt.is_some()
                    && t.chosen.first() == tgt.as_ref()
                    && t.verdict == Verdict::Attributed
            })
            .count(),
        in_group: ts
            .iter()
            .filter(|t| in_group(t) && t.verdict == Verdict::Attributed)
            .count(),
        confident_wrong: ts
            .iter()
            .filter(|t| {
                t.verdict == Verdict::Attributed && t.confident && t.chosen.first() != tgt.as_ref()
            })
            .count(),
        median_rel_error: median(&mut re),
        coverage: (!cov.is_empty())
            .then(|| cov.iter().filter(|c| **c).count() as f64 / cov.len() as f64),
        median_shrinkage: median(&mut sh),
        named: named.into_iter().take(3).collect(),
    }
}

/// Text table of the scores.
pub fn format_scores(s: &SuiteScores) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(o, "proof suite: {} trials per case, seed {}, truth noise {:.1} %, assumed {:.1} %; configuration gap (truth − twin baselines) {:.1} % RMS",
        s.options.trials, s.options.seed, 100.0 * s.options.noise_frac, 100.0 * s.options.diagnosis.field_noise_frac, s.configuration_gap_pct);
    if s.options.aux_rows {
        let _ = writeln!(o, "auxiliary rows: one standstill and one tow ({AUX_TOW_SPEED_KMH} km/h, shovel lifted) per campaign, sensor noise {:.0} N (1 SD) + 10 N quantisation", super::diagnose::AUX_SENSOR_SD_N);
    }
    let _ = writeln!(
        o,
        "{:<44} {:>5} {:>5} {:>5} {:>5} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6}  named",
        "case",
        "det",
        "none",
        "attr",
        "unex",
        "first",
        "group",
        "wrong!",
        "relerr",
        "cover",
        "shrink"
    );
    let f = |x: Option<f64>| x.map(|v| format!("{:.2}", v)).unwrap_or_else(|| "–".into());
    for c in &s.cases {
        let _ = writeln!(
            o,
            "{:<44} {:>5} {:>5} {:>5} {:>5} {:>6} {:>6} {:>6} {:>7} {:>6} {:>6}  {}",
            c.case,
            c.detectable,
            c.none,
            c.attributed,
            c.unexplained,
            c.named_first,
            c.in_group,
            c.confident_wrong,
            f(c.median_rel_error),
            f(c.coverage),
            f(c.median_shrinkage),
            c.named
                .iter()
                .map(|(n, k)| format!("{n}:{k}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    let _ = writeln!(o, "single in-library: {:.0} % detectable; of those named first {:.0} % (within named group {:.0} %); {:.0} % of them distinguishable from every other library effect, named first {:.0} % of those; null false attribution {:.0} %; out-of-library unexplained {:.0} % (confidently attributed {:.0} %); leave-one-out confident wrong {:.0} % ({:.0} % where the remaining library holds an exact alias, {:.0} % elsewhere); median held-out shrinkage {:.0} %; median magnitude error {:.0} %  ({:.1} s)",
        100.0 * s.single_detectable, 100.0 * s.single_named_first, 100.0 * s.single_in_group, 100.0 * s.single_distinguishable, 100.0 * s.single_named_first_distinguishable, 100.0 * s.null_false_attribution, 100.0 * s.out_of_library_unexplained, 100.0 * s.out_of_library_confident,
        100.0 * s.leave_out_confident_wrong, 100.0 * s.leave_out_confident_wrong_aliased, 100.0 * s.leave_out_confident_wrong_unaliased, 100.0 * s.median_shrinkage, 100.0 * s.median_rel_error, s.wall_s);
    o
}

/// Confusion tables: for each single injection, the effect named first (by verdict:
/// `none`, `unexplained`, or the effect; detectable trials / all trials); for each leave-out,
/// the effect the gap was handed to, confidently (the diagnosis's own `confident`) or hedged.
pub fn format_confusion(s: &SuiteScores) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let label = |t: &Trial| -> String {
        match (t.verdict, t.chosen.first()) {
            (Verdict::Attributed, Some(e)) => e.name().to_string(),
            (v, _) => format!("{v:?}").to_lowercase(),
        }
    };
    let mut cols: Vec<String> = vec!["none".into(), "unexplained".into()];
    cols.extend(Effect::ALL.iter().map(|e| e.name().to_string()));
    let short = |c: &str| -> String { c.chars().take(11).collect() };
    let header = |o: &mut String, first: &str| {
        let _ = write!(o, "{first:<34}");
        for c in &cols {
            let _ = write!(o, " {:>11}", short(c));
        }
        let _ = writeln!(o);
    };
    // One table: a row per effect with trials of `kind`, a cell per verdict column.
    let table = |o: &mut String,
                 title: &str,
                 first: &str,
                 kind: fn(Effect) -> Injection,
                 cell: &dyn Fn(&[&Trial], &str) -> String| {
        let _ = writeln!(o, "{title}");
        header(o, first);
        for e in Effect::ALL {
            let ts: Vec<&Trial> = s.trials.iter().filter(|t| t.injection == kind(e)).collect();
            if ts.is_empty() {
                continue;
            }
            let _ = write!(o, "{:<34}", e.name());
            for c in &cols {
                let here: Vec<&Trial> = ts.iter().copied().filter(|t| label(t) == *c).collect();
                let text = if here.is_empty() {
                    ".".to_string()
                } else {
                    cell(&here, c)
                };
                let _ = write!(o, " {text:>11}");
            }
            let _ = writeln!(o);
        }
    };
    table(
        &mut o,
        "confusion, single injections: named first, detectable/all trials",
        "injected",
        Injection::Single,
        &|here, _| {
            let det = here.iter().filter(|t| t.detectable).count();
            format!("{det}/{}", here.len())
        },
    );
    table(
        &mut o,
        "confusion, leave-one-effect-out: handed to, confident/all (confident = posterior ≥ 0.95, no prior conflict, no physics flag, no generic alias)",
        "left out (injected)",
        Injection::LeaveOut,
        &|here, c| {
            let conf = here
                .iter()
                .filter(|t| t.verdict == Verdict::Attributed && t.confident)
                .count();
            if t_attributed(c) {
                format!("{conf}/{}", here.len())
            } else {
                format!("{}", here.len())
            }
        },
    );
    o
}

fn t_attributed(c: &str) -> bool {
    c != "none" && c != "unexplained"
}

/// `twin gap validate`.
pub fn run_cli(a: &crate::gap_cmd::ValidateArgs) -> anyhow::Result<()> {
    let twin = Emulator::from_cache(&super::cache::RunCache::load(&a.sim)?)?;
    let truth =
        Emulator::from_cache_borrowing(&super::cache::RunCache::load(&a.truth)?, Some(&twin))?;
    if !truth.borrowed.is_empty() {
        tracing::warn!(
            "truth set incomplete: {} sensitivity column(s) borrowed from the twin (run `twin gap sweep --set truth`)",
            truth.borrowed.len()
        );
    }
    let opt = SuiteOptions {
        trials: a.trials,
        seed: a.seed,
        noise_frac: 0.015,
        diagnosis: Options {
            level_sd_frac: a.level_sd,
            ..Options::default()
        },
        aux_rows: a.aux_rows,
    };
    let s = run_suite(&truth, &twin, &opt)?;
    match a.format.as_str() {
        "json" => println!("{}", serde_json::to_string_pretty(&s)?),
        "text" => print!("{}", format_scores(&s)),
        "confusion" => print!("{}{}", format_scores(&s), format_confusion(&s)),
        other => anyhow::bail!("unknown format '{other}': use text, confusion or json"),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gap::emulator::tests::synthetic_cache;

    fn suite(aux_rows: bool) -> SuiteScores {
        let twin = Emulator::from_cache(&synthetic_cache("twin", 1, 0.0)).unwrap();
        // Another "configuration": a few % of point-to-point wobble on the baselines.
        let truth = Emulator::from_cache(&synthetic_cache("truth", 101, 1.0)).unwrap();
        let opt = SuiteOptions {
            trials: 6,
            seed: 3,
            noise_frac: 0.015,
            diagnosis: Options::default(),
            aux_rows,
        };
        run_suite(&truth, &twin, &opt).unwrap()
    }

    #[test]
    fn aux_rows_raise_named_first() {
        let (without, with) = (suite(false), suite(true));
        // Same digging data in both (separate noise stream for the auxiliary rows).
        let dig = |s: &SuiteScores| -> Vec<f64> { s.trials.iter().map(|t| t.injected).collect() };
        assert_eq!(dig(&without), dig(&with));
        assert!(
            with.single_named_first > without.single_named_first,
            "named first: with {} without {}",
            with.single_named_first,
            without.single_named_first
        );
        let case = |s: &SuiteScores, e: Effect| {
            s.cases
                .iter()
                .find(|c| c.case == e.name())
                .map(|c| (c.named_first, c.trials))
                .unwrap()
        };
        for e in [Effect::RollingResistance, Effect::SensorOffset] {
            let (k, n) = case(&with, e);
            assert_eq!(k, n, "{e:?} with aux rows");
        }
        assert_eq!(with.null_false_attribution, 0.0);
        assert!(with.leave_out_confident_wrong <= 0.1);
        assert!(format_scores(&with).contains("auxiliary rows: one standstill and one tow"));
        assert!(!format_scores(&without).contains("auxiliary rows"));
    }
}

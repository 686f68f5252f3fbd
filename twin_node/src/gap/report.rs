//! The report of `twin gap FIELD`: Markdown with SVG plots (plotters) and JSON, and the DEM
//! re-run of the shrinkage check.

use super::cache::{RunCache, RunKind};
use super::candidates::Effect;
use super::diagnose::{
    diagnose, fmt_magnitude, shrinkage, Diagnosis, Holdout, Options, Shrinkage, Verdict,
};
use super::emulator::{check_errors, CheckError, Emulator, Magnitudes};
use super::field::{levels, read_field, FieldPoint, PointKind};
use crate::plant_setup::{build_tile, PlantArgs};
use anyhow::{Context, Result};
use dem_core::plant::steady::{run_steady, SteadyOptions};
use dem_core::plant::{PlcConfig, Setpoints};
use plotters::prelude::*;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// Everything the report shows.
#[derive(Debug, Serialize)]
pub struct Report {
    /// Field file.
    pub field: String,
    /// Twin cache.
    pub sim: String,
    /// Twin configuration.
    pub config: super::cache::CacheConfig,
    /// The diagnosis.
    pub diagnosis: Diagnosis,
    /// DEM re-run shrinkage (with `--rerun`).
    pub dem_shrinkage: Option<Shrinkage>,
    /// Emulator error against direct DEM runs (`check` set), if cached.
    pub emulator_check: Vec<CheckError>,
    /// Wall time of the diagnosis (without / with the DEM re-run), s.
    pub wall_s: (f64, f64),
}

/// `twin gap FIELD`.
pub fn run_cli(a: &crate::gap_cmd::DiagnoseArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let Some(field_path) = &a.field else {
        anyhow::bail!(
            "give a field CSV: `twin gap FIELD` (or `twin gap sweep` / `twin gap validate`)"
        );
    };
    let field = read_field(field_path)?;
    let cache = RunCache::load(&a.sim)?;
    let em = Emulator::from_cache(&cache)?;
    let opt = Options {
        holdout: Holdout::parse(&a.holdout)?,
        field_noise_frac: a.field_noise,
        level_sd_frac: a.level_sd,
        ..Options::default()
    };
    let d = diagnose(&field, &em, &opt)?;
    let t_diag = t0.elapsed().as_secs_f64();
    let check_path = a.sim.with_file_name("check.json");
    let emulator_check = match RunCache::load(&check_path) {
        Ok(c)
            if c.config.amplitude_m == cache.config.amplitude_m
                && c.config.seed == cache.config.seed =>
        {
            check_errors(&em, &cache, &c)
        }
        _ => Vec::new(),
    };
    let dem_shrinkage = if a.rerun && !d.chosen.is_empty() {
        Some(dem_rerun(&cache, &em, &d)?)
    } else {
        None
    };
    let rep = Report {
        field: field_path.display().to_string(),
        sim: a.sim.display().to_string(),
        config: cache.config.clone(),
        diagnosis: d,
        dem_shrinkage,
        emulator_check,
        wall_s: (t_diag, t0.elapsed().as_secs_f64()),
    };
    let stem = field_path
        .file_stem()
        .map(|s| s.to_string_lossy().replace("_training", ""))
        .unwrap_or_else(|| "gap".into());
    let md = markdown(&rep, &stem, &field);
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        plots(&rep, &field, &em, out, &stem)?;
        std::fs::write(out.join(format!("{stem}.md")), &md)?;
        std::fs::write(
            out.join(format!("{stem}.json")),
            serde_json::to_string_pretty(&rep)?,
        )?;
        tracing::info!("report written to {}/{stem}.md", out.display());
    }
    match a.format.as_str() {
        "json" => println!("{}", serde_json::to_string_pretty(&rep)?),
        "markdown" | "md" | "text" => println!("{md}"),
        other => anyhow::bail!("unknown format '{other}': use markdown or json"),
    }
    Ok(())
}

/// Re-runs the DEM with the chosen effect at each frequency fold's fitted magnitude at that
/// fold's held-out points (leave-one-frequency-out; speed folds where frequency folds are
/// not in the scheme). Effects acting after the DEM are added exactly to a baseline re-run.
fn dem_rerun(cache: &RunCache, em: &Emulator, d: &Diagnosis) -> Result<Shrinkage> {
    let m = d
        .ranking
        .iter()
        .find(|m| m.effects == d.chosen)
        .context("chosen model not in ranking")?;
    let scheme = d
        .folds
        .first()
        .map(|f| f.scheme)
        .unwrap_or(Holdout::Frequency);
    let c = &cache.config;
    if c.kinematics != super::cache::KINEMATICS_VERSION {
        anyhow::bail!(
            "the run cache was made with vibration kinematics v{} and this twin has v{}: \
             re-run `twin gap sweep` before `--rerun`",
            c.kinematics,
            super::cache::KINEMATICS_VERSION
        );
    }
    let pa = PlantArgs {
        soil: c.soil.clone(),
        shovel: c.shovel.clone(),
        depth: c.depth_m,
        preset: c.preset.clone(),
        seed: c.seed,
        amplitude: Some(c.amplitude_m),
        hysteretic_damping: c.hysteretic_damping,
        cohesion_scale: c.cohesion_scale,
        restitution_floor: c.restitution_floor,
        stiffness_scale: None,
        trimers: None,
        dimers: None,
        tile_length: None,
        strip_width: None,
        crop: false,
        base_radius: None,
        radius_spread: None,
        effects: None,
    };
    let current_shape = super::cache::soil_shape_of(&pa)?;
    if c.soil_shape != current_shape {
        anyhow::bail!(
            "the run cache was made with soil shape '{}' and this twin has '{current_shape}': \
             re-run `twin gap sweep` before `--rerun`",
            c.soil_shape
        );
    }
    let opts = SteadyOptions {
        window_travel_m: c.window_travel_m,
        max_warmup_travel_m: c.max_warmup_travel_m,
        ..SteadyOptions::default()
    };
    let dem_acting = d.chosen.iter().any(|e| e.part() == "DEM");
    let mut per = Vec::new();
    for (fi, f) in d
        .folds
        .iter()
        .enumerate()
        .filter(|(_, f)| f.scheme == scheme)
    {
        let mut mag = Magnitudes::default();
        for (e, t) in m.effects.iter().zip(&m.fold_theta[fi]) {
            e.set(&mut mag, *t);
        }
        for &i in &f.held {
            let o = &d.points[i];
            let j = o.em;
            let before = o.residual_n;
            let twin_after = if dem_acting {
                let sp = Setpoints {
                    frequency_hz: o.frequency_hz,
                    speed_kmh: o.speed_kmh,
                }
                .validate()?;
                let mut cfg = pa.config(sp, PlcConfig::default())?;
                cfg.digging.base_radius = c.base_radius_m;
                cfg.effects = Effect::to_effects(&mag);
                cfg.validate()?;
                let tile = build_tile(&cfg)?;
                let r = run_steady(cfg, tile, &opts)?;
                // The re-run is one seed: shift it by the seed-mean − seed-1 baseline so the
                // comparison carries the same seed averaging as the baseline.
                let b1 = cache
                    .find(RunKind::Base, o.frequency_hz, o.speed_kmh)
                    .into_iter()
                    .find(|b| b.seed == c.seed)
                    .map(|b| b.plc_draught_n)
                    .unwrap_or(em.points[j].base_n);
                tracing::info!(
                    "re-run {} Hz {} km/h with {:?}: {:.0} N",
                    o.frequency_hz,
                    o.speed_kmh,
                    d.chosen,
                    r.plc_draught_n
                );
                r.plc_draught_n + (em.points[j].base_n - b1)
            } else {
                em.plc_draught(j, &mag)
            };
            per.push((fi, i, before, o.field_n - twin_after));
        }
    }
    // Re-number folds from 0 for the SE computation.
    let ids: Vec<usize> = levels(per.iter().map(|p| p.0 as f64))
        .into_iter()
        .map(|x| x as usize)
        .collect();
    let per: Vec<_> = per
        .into_iter()
        .map(|p| {
            (
                ids.iter().position(|&x| x == p.0).unwrap_or(0),
                p.1,
                p.2,
                p.3,
            )
        })
        .collect();
    Ok(shrinkage(
        if dem_acting {
            "DEM re-run"
        } else {
            "exact (effect acts after the DEM)"
        },
        per,
        ids.len(),
    ))
}

fn names(v: &[Effect]) -> String {
    if v.is_empty() {
        "—".into()
    } else {
        v.iter().map(|e| e.name()).collect::<Vec<_>>().join(" + ")
    }
}

/// The Markdown report.
pub fn markdown(r: &Report, stem: &str, field: &[FieldPoint]) -> String {
    let d = &r.diagnosis;
    let b = &d.breakdown;
    let mut s = String::new();
    let c = &r.config;
    let _ = writeln!(s, "# Sim-to-real gap: {stem}\n");
    let n_aux = field.iter().filter(|p| p.kind.is_aux()).count();
    let count = |k: PointKind| field.iter().filter(|p| p.kind == k).count();
    let points = if n_aux == 0 {
        format!("{} points", field.len())
    } else {
        format!(
            "{} operating points and {n_aux} auxiliary rows: {} standstill, {} tow",
            field.len() - n_aux,
            count(PointKind::Standstill),
            count(PointKind::Tow)
        )
    };
    let warm_up = if c.max_warmup_travel_m > 0.0 {
        format!(
            "each run warmed up until its draught settled (at most {} m)",
            c.max_warmup_travel_m
        )
    } else {
        "each run warmed up over a fixed 1 m".to_string()
    };
    let _ = writeln!(s, "Field data `{}` ({points}) against the twin cache `{}` ({} soil, {} shovel, {} m, {} preset, amplitude {:.1} mm, base radius {:.0} mm, seeds from {}; {}, then {} m averaged). Generated by `twin gap {} --out <dir>{}`.\n",
        r.field, r.sim, c.soil, c.shovel, c.depth_m, c.preset, c.amplitude_m * 1e3, c.base_radius_m * 1e3, c.seed, warm_up, c.window_travel_m, r.field, if r.dem_shrinkage.is_some() { " --rerun" } else { "" });
    let _ = writeln!(s, "**Conclusion.** {}\n", d.summary);
    let _ = writeln!(s, "## 1. Where the gap lies\n");
    let level = if d.options.level_sd_frac > 0.0 {
        format!(" A model-form level discrepancy of {:.1} % of the twin's draught (1 SD, assumed with `--level-sd`) is common to all points, with the twin's packing scale.", 100.0 * d.options.level_sd_frac)
    } else {
        String::new()
    };
    let _ = writeln!(s, "Field and twin are both PLC steady means (the twin through its own load-cell filter, cycle sampling and 10 N quantisation). σ per point = {:.1} % field repeatability (assumed) ⊕ twin SE (packing-seed spread) ⊕ quantisation.{level}\n", 100.0 * d.options.field_noise_frac);
    let _ = writeln!(
        s,
        "![draught](./{stem}_draught.svg)\n\n![residual](./{stem}_residual.svg)\n"
    );
    let _ = writeln!(s, "| run | f (Hz) | v (km/h) | field (N) | twin (N) | field − twin (N) | % | 95 % CI (N) |\n|---|---|---|---|---|---|---|---|");
    for o in d.points.iter().filter(|o| !o.kind.is_aux()) {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {:.0} ± {:.0} | {:+.0} | {:+.1} | {:+.0} … {:+.0} |",
            o.order + 1,
            o.frequency_hz,
            o.speed_kmh,
            o.field_n,
            o.twin_n,
            o.twin_se_n,
            o.residual_n,
            100.0 * o.residual_n / o.twin_n,
            o.residual_n - 1.96 * o.sigma_n,
            o.residual_n + 1.96 * o.sigma_n
        );
    }
    if n_aux > 0 {
        let _ = writeln!(s, "\nAuxiliary rows (shovel lifted, no soil force: the twin reads 0 N; σ = {:.0} N sensor noise ⊕ quantisation, not the draught-proportional repeatability). They are calibration data in every fold, never held out, and not part of the breakdown by frequency and speed below.\n", super::diagnose::AUX_SENSOR_SD_N);
        let _ = writeln!(s, "| run | kind | f (Hz) | v (km/h) | reading (N) | twin (N) | 95 % CI (N) |\n|---|---|---|---|---|---|---|");
        for o in d.points.iter().filter(|o| o.kind.is_aux()) {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:+.0} | 0 | {:+.0} … {:+.0} |",
                o.order + 1,
                o.kind.name(),
                o.frequency_hz,
                o.speed_kmh,
                o.field_n,
                o.residual_n - 1.96 * o.sigma_n,
                o.residual_n + 1.96 * o.sigma_n
            );
        }
    }
    let _ = writeln!(
        s,
        "\n- Bias: {:+.0} N ({:+.1} %), 95 % t-interval {:+.0} … {:+.0} N; RMS {:.0} N.",
        b.bias.mean, b.bias_pct, b.bias.lo, b.bias.hi, b.rms_n
    );
    let _ = writeln!(
        s,
        "- χ² of the twin as is: {:.1} (99 % limit for {} {}: {:.1}) → the gap is {}.",
        b.chi2_null,
        d.points.len(),
        if n_aux == 0 {
            "points"
        } else {
            "rows, auxiliary ones included"
        },
        b.chi2_null_limit,
        if b.significant {
            "**significant**"
        } else {
            "within the noise"
        }
    );
    let lv = |v: &[super::diagnose::LevelGap], u: &str| {
        v.iter()
            .map(|l| {
                format!(
                    "{} {u}: {:+.0} N ({:+.1} %, CI {:+.0} … {:+.0})",
                    l.level, l.residual.mean, l.relative_pct, l.residual.lo, l.residual.hi
                )
            })
            .collect::<Vec<_>>()
            .join("; ")
    };
    let _ = writeln!(s, "- By frequency: {}.", lv(&b.by_frequency, "Hz"));
    let _ = writeln!(s, "- By speed: {}.", lv(&b.by_speed, "km/h"));
    let _ = writeln!(
        s,
        "- Drift over run order: {:+.2} % per run (95 % CI {:+.2} … {:+.2}).",
        b.drift_pct_per_run.mean, b.drift_pct_per_run.lo, b.drift_pct_per_run.hi
    );
    if let Some(p) = b.power_consistency {
        let _ = writeln!(s, "- Field drawbar power vs draught × speed: largest deviation {:.2} % (the file is self-consistent, power adds no independent information).", 100.0 * p);
    }
    let _ = writeln!(s, "- Frequency content and lag (PSD, coherence, cross-correlation with dF/dt) need time series; this file holds steady means only, so they are not computed.\n");
    let _ = writeln!(s, "## 2. Which effect\n");
    let _ = writeln!(s, "Each library effect and each pair, fitted by bounded weighted least squares (bounds = priors), scored on held-out blocks ({}). Admissible: held-out RMSE cut ≥ {:.0} %, ΔBIC > 2 against the twin as is, no lack of fit (χ² < 99 % quantile). The best admissible single is chosen; a pair only with a Bayes factor > 20 over it and a 20 % lower held-out RMSE.\n",
        d.folds.iter().map(|f| f.name.clone()).collect::<Vec<_>>().join(", "), 100.0 * super::diagnose::MIN_CV_REDUCTION);
    if n_aux > 0 {
        let _ = writeln!(s, "Where the auxiliary rows show a gap themselves (χ² of the twin's 0 N above its 99 % quantile), a model holding an effect they measure (offset, rolling resistance) may instead pass the held-out test by predicting the held-out digging points within the noise (held-out GLS χ² below its 99 % quantile): the rows fix its magnitude in every fold, and the gap it explains can sit in them alone.\n");
    }
    let _ = writeln!(s, "![ranking](./{stem}_ranking.svg)\n");
    let _ = writeln!(s, "| rank | model | magnitudes (all points) | held-out RMSE (N) | reduction | BIC | ln evidence | fits | admissible |\n|---|---|---|---|---|---|---|---|---|");
    let _ = writeln!(
        s,
        "| – | twin as is | – | {:.0} | – | {:.1} | {:.1} | {} | – |",
        d.null.cv_rmse,
        d.null.bic,
        d.null.log_evidence,
        if d.null.fits { "yes" } else { "no" }
    );
    for (k, m) in d.ranking.iter().take(15).enumerate() {
        let mags = m
            .effects
            .iter()
            .zip(&m.theta)
            .zip(&m.at_bound)
            .map(|((e, t), ab)| {
                format!(
                    "{}{}",
                    fmt_magnitude(*e, *t),
                    if *ab { " (bound)" } else { "" }
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.0} | {:+.0} % | {:.1} | {:.1} | {} | {} |",
            k + 1,
            names(&m.effects),
            mags,
            m.cv_rmse,
            100.0 * m.cv_reduction,
            m.bic,
            m.log_evidence,
            if m.fits { "yes" } else { "no" },
            if m.admissible { "**yes**" } else { "no" }
        );
    }
    let verdict = match d.verdict {
        Verdict::None => "**none** (no significant gap)".to_string(),
        Verdict::Attributed => format!(
            "**attributed** to {} ({})",
            names(&d.chosen),
            d.chosen
                .iter()
                .map(|e| fmt_magnitude(*e, e.get(&d.magnitudes)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        Verdict::Unexplained => format!(
            "**unexplained** structured residual (best partial model: {})",
            names(&d.chosen)
        ),
    };
    let _ = writeln!(s, "\nVerdict: {verdict}.");
    if !d.equally_good.is_empty() {
        let _ = writeln!(
            s,
            " Equally good on this design: {}.",
            names(&d.equally_good)
        );
    }
    if d.verdict == Verdict::Attributed {
        if d.confident {
            let _ = writeln!(s, "\nThe attribution is **confident** (posterior ≥ {:.2}, no prior conflict, no physics flag, not mimicked by a generic constant or scale).", super::diagnose::CONFIDENT);
        } else {
            let _ = writeln!(
                s,
                "\nThe attribution is **not confident**: {}.",
                d.caveats.join("; ")
            );
        }
    }
    if !d.generic.is_empty() {
        let _ = writeln!(s, "\n**Generic alternatives.** The library can never be complete for \"something adds a constant force\" or \"something scales the draught\". Each effect of the {} model is replaced by a generic constant force and by a generic scale of the twin's own draught, whose magnitude prior is the effect's prior mapped onto the generic column (the same prior on the size of the gap, so the Bayes factor weighs the shape only); where the replacement stays in the {:.0} % credible set of the two (same noise model and level as \"equally good\"), the effect cannot be told from unmodelled effects of that class and is never a confident attribution.\n",
            if d.verdict == Verdict::Attributed { "chosen" } else { "best partial" }, 100.0 * super::diagnose::CONFIDENT);
        let _ = writeln!(s, "| model | effect replaced | by | cos on design | generic magnitude | ln Bayes factor | P(model vs generic) | told apart |\n|---|---|---|---|---|---|---|---|");
        for c in &d.generic {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.3} | {} | {:+.2} | {:.2} | {} |",
                names(&c.model),
                c.effect.name(),
                c.generic.name(),
                c.cosine,
                c.generic.describe(c.magnitude),
                c.log_bayes_factor,
                c.probability,
                if c.indistinguishable { "**no**" } else { "yes" }
            );
        }
        let said = &d.generic_summary;
        if !said.is_empty() {
            let _ = writeln!(s);
        }
        for g in said {
            let _ = writeln!(s, "- {}.", sentence_case(g));
        }
    }
    let _ = writeln!(s, "\nPosterior probability of each single explanation (evidence: GLS likelihood integrated over the prior range of the magnitude, which carries the Occam factor a BIC penalty approximates; prior ½ on the twin as is, ½ shared by the effects). It says which effect the data favour *if* one library effect acts; the verdict above also needs the held-out and lack-of-fit tests.\n");
    if d.verdict == Verdict::Unexplained {
        let _ = writeln!(s, "Here no model passes the lack-of-fit test, so these probabilities only rank models that all misfit; they are not an attribution.\n");
    }
    let _ = writeln!(s, "| model | posterior |\n|---|---|");
    for p in &d.posterior {
        let label = if p.effects.is_empty() {
            "twin as is".to_string()
        } else {
            names(&p.effects)
        };
        let _ = writeln!(s, "| {label} | {:.3} |", p.probability);
    }
    let id = &d.identifiability;
    let aux = super::diagnose::aux_rows(&d.points);
    let _ = writeln!(s, "\n## 3. What the data cannot decide (identifiability)\n");
    let _ = writeln!(s, "Weighted cosines of the library columns on the observed design (|cos| ≥ {} = indistinguishable), condition number {:.0}.\n", super::diagnose::CONFOUND_COSINE, id.condition_number);
    let _ = write!(s, "| |");
    for e in &id.effects {
        let _ = write!(s, " {} |", e.name());
    }
    let _ = write!(s, "\n|---|");
    for _ in &id.effects {
        let _ = write!(s, "---|");
    }
    let _ = writeln!(s);
    for (a, ea) in id.effects.iter().enumerate() {
        let _ = write!(s, "| {} |", ea.name());
        for b in 0..id.effects.len() {
            let _ = write!(s, " {:.2} |", id.cosine[a][b]);
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    for cpair in &id.confounded {
        let _ = writeln!(
            s,
            "- **{} ~ {}** (cos {:.3}): separate by {}.",
            cpair.a.name(),
            cpair.b.name(),
            cpair.cosine,
            cpair.experiment
        );
    }
    for gc in id
        .generic_cosines
        .iter()
        .filter(|g| g.cosine.abs() >= super::diagnose::CONFOUND_COSINE)
    {
        let _ = writeln!(
            s,
            "- **{} ~ {}** (cos {:.3}): steady means on this design cannot tell it from {} outside the library; separate by {}.",
            gc.effect.name(),
            gc.generic.class(),
            gc.cosine,
            gc.generic.class(),
            gc.effect.isolating_experiment_given(aux)
        );
    }
    if let Some(a) = &id.auxiliary {
        for x in &a.sentences {
            let _ = writeln!(s, "- Auxiliary rows: {}.", sentence_case(x));
        }
    }
    for (e, why) in &id.invisible {
        let _ = writeln!(s, "- **{}** is invisible here: {}.", e.name(), why);
    }
    for (e, why) in &id.physics_flags {
        let _ = writeln!(s, "- **{}**: {}.", e.name(), why);
    }
    let _ = writeln!(s, "\nSmallest detectable magnitude of each effect on this design (its gap alone reaches the 99 % χ² noise limit); below it a \"none\" verdict cannot rule the effect out, and an effect whose limit lies beyond its prior is undetectable here:\n");
    for l in &id.detection_limits {
        let (lo, hi) = l.effect.bounds();
        let range = if lo < 0.0 {
            format!(
                "outside {} … {}",
                fmt_magnitude(l.effect, -l.magnitude),
                fmt_magnitude(l.effect, l.magnitude)
            )
        } else {
            format!("above {}", fmt_magnitude(l.effect, l.magnitude))
        };
        let _ = writeln!(
            s,
            "- {}: {range}{}",
            l.effect.name(),
            if l.within_prior {
                String::new()
            } else {
                format!(
                    " — beyond its prior ({} … {}): **undetectable** here",
                    fmt_magnitude(l.effect, lo),
                    fmt_magnitude(l.effect, hi)
                )
            }
        );
    }
    let _ = writeln!(s, "\nProfile likelihoods (95 % interval Δχ² ≤ 3.84 within the prior; *flat* = wider than half the prior):\n");
    let _ = writeln!(s, "![profiles](./{stem}_profiles.svg)\n");
    for p in id.profiles.iter().chain(&id.pair_profiles) {
        let nu = p
            .nuisance
            .map(|u| format!(" with {} free", u.name()))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "- {}{}: {} … {}{}",
            p.effect.name(),
            nu,
            fmt_magnitude(p.effect, p.interval.0),
            fmt_magnitude(p.effect, p.interval.1),
            if p.flat { " (flat)" } else { "" }
        );
    }
    let _ = writeln!(s, "\n## 4. How far the gap shrinks\n");
    let sh = |s: &mut String, x: &Shrinkage| {
        let _ = writeln!(s, "- {}: held-out RMS gap {:.0} ± {:.0} N → {:.0} ± {:.0} N; {:.0} ± {:.0} % removed (fold SEs).", x.source, x.before_rmse.0, x.before_rmse.1, x.after_rmse.0, x.after_rmse.1, 100.0 * x.fraction_removed.0, 100.0 * x.fraction_removed.1);
    };
    match &d.shrinkage {
        Some(x) => sh(&mut s, x),
        None => {
            let _ = writeln!(s, "- No model chosen: nothing to shrink.");
        }
    }
    if let Some(x) = &r.dem_shrinkage {
        sh(&mut s, x);
        let _ = writeln!(
            s,
            "\n| f (Hz) | v (km/h) | gap before (N) | gap after, re-run (N) |\n|---|---|---|---|"
        );
        for p in &x.per_point {
            let o = &d.points[p.1];
            let _ = writeln!(
                s,
                "| {} | {} | {:+.0} | {:+.0} |",
                o.frequency_hz, o.speed_kmh, p.2, p.3
            );
        }
    } else if !d.chosen.is_empty() {
        let _ = writeln!(s, "- DEM re-run not done (run with `--rerun`).");
    }
    let _ = writeln!(s, "\n## 5. Emulator\n");
    let _ = writeln!(s, "Per point: baseline PLC draught (mean over the cached seeds) plus, per DEM effect (cohesion scale, depth offset, friction reduction where Vr > 1), the perturbed runs' difference from the baseline of their own seed, averaged over the seeds, linear in the magnitude; soil inertia, rolling resistance, gain and offset are exact. Pooled seed SD of a single run: {}.\n",
        if r.diagnosis.points.is_empty() { "–".into() } else { format!("{:.1} %", 100.0 * d.points.iter().filter(|o| !o.kind.is_aux()).map(|o| o.twin_se_n / o.twin_n).sum::<f64>() / (d.points.len() - n_aux) as f64 * 2f64.sqrt()) });
    if r.emulator_check.is_empty() {
        let _ = writeln!(s, "No check runs cached (`twin gap sweep --set check`).");
    } else {
        let _ = writeln!(s, "Check against direct DEM runs at intermediate magnitudes (effect relative to the same-seed baseline):\n\n| effect | magnitude | f (Hz) | v (km/h) | DEM effect (N) | emulated (N) | error (N) |\n|---|---|---|---|---|---|---|");
        for e in &r.emulator_check {
            let _ = writeln!(
                s,
                "| {:?} | {} | {} | {} | {:+.0} | {:+.0} | {:+.0} |",
                e.kind,
                e.magnitude,
                e.frequency_hz,
                e.speed_kmh,
                e.dem_effect_n,
                e.emulated_effect_n,
                e.emulated_effect_n - e.dem_effect_n
            );
        }
    }
    let _ = writeln!(
        s,
        "\nDiagnosis wall time {:.2} s (emulator), {:.0} s with the DEM re-run.",
        r.wall_s.0, r.wall_s.1
    );
    s
}

fn draw_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plot: {e:?}")
}

/// SVG plots next to the report.
pub fn plots(
    r: &Report,
    field: &[FieldPoint],
    em: &Emulator,
    out: &Path,
    stem: &str,
) -> Result<()> {
    let d = &r.diagnosis;
    // 1. Draught against speed per frequency: field points, twin, twin + chosen effect.
    {
        let p = out.join(format!("{stem}_draught.svg"));
        let root = SVGBackend::new(&p, (720, 440)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let ymax = field
            .iter()
            .filter(|f| !f.kind.is_aux())
            .map(|f| f.draught_n)
            .chain(d.points.iter().map(|o| o.twin_n))
            .fold(0.0, f64::max)
            * 1.15
            / 1000.0;
        let vmax = field
            .iter()
            .filter(|f| !f.kind.is_aux())
            .map(|f| f.speed_kmh)
            .fold(0.0, f64::max)
            * 1.1;
        let mut ch = ChartBuilder::on(&root)
            .caption(
                "draught: field (dots), twin (solid), twin + chosen effect (dashed)",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..vmax, 0.0..ymax)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("speed (km/h)")
            .y_desc("draught (kN)")
            .draw()
            .map_err(draw_err)?;
        // Digging points only: the auxiliary rows have no twin draught curve.
        let dig: Vec<&super::diagnose::Obs> =
            d.points.iter().filter(|o| !o.kind.is_aux()).collect();
        for (k, f) in levels(dig.iter().map(|o| o.frequency_hz))
            .into_iter()
            .enumerate()
        {
            let col = Palette99::pick(k).to_rgba();
            let mut pts: Vec<&super::diagnose::Obs> = dig
                .iter()
                .copied()
                .filter(|o| (o.frequency_hz - f).abs() < 1e-6)
                .collect();
            pts.sort_by(|a, b| a.speed_kmh.total_cmp(&b.speed_kmh));
            ch.draw_series(LineSeries::new(
                pts.iter().map(|o| (o.speed_kmh, o.twin_n / 1000.0)),
                col.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(format!("{f} Hz"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], col.stroke_width(2)));
            ch.draw_series(
                pts.iter()
                    .map(|o| Circle::new((o.speed_kmh, o.field_n / 1000.0), 4, col.filled())),
            )
            .map_err(draw_err)?;
            if !d.chosen.is_empty() {
                ch.draw_series(DashedLineSeries::new(
                    pts.iter()
                        .map(|o| (o.speed_kmh, em.plc_draught(o.em, &d.magnitudes) / 1000.0)),
                    5,
                    4,
                    col.stroke_width(1),
                ))
                .map_err(draw_err)?;
            }
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    // 2. Residual per point with 95 % intervals.
    {
        let p = out.join(format!("{stem}_residual.svg"));
        let root = SVGBackend::new(&p, (720, 360)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let lim = d
            .points
            .iter()
            .map(|o| o.residual_n.abs() + 2.0 * o.sigma_n)
            .fold(1.0, f64::max)
            * 1.1;
        let n = d.points.len();
        let mut ch = ChartBuilder::on(&root)
            .caption("field − twin per run (95 % interval)", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..(n as f64 + 1.0), -lim..lim)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("run (order in the file)")
            .y_desc("N")
            .draw()
            .map_err(draw_err)?;
        ch.draw_series(LineSeries::new(
            vec![(0.0, 0.0), (n as f64 + 1.0, 0.0)],
            BLACK,
        ))
        .map_err(draw_err)?;
        for o in &d.points {
            let x = o.order as f64 + 1.0;
            ch.draw_series(std::iter::once(PathElement::new(
                vec![
                    (x, o.residual_n - 1.96 * o.sigma_n),
                    (x, o.residual_n + 1.96 * o.sigma_n),
                ],
                BLUE,
            )))
            .map_err(draw_err)?;
            ch.draw_series(std::iter::once(Circle::new(
                (x, o.residual_n),
                4,
                BLUE.filled(),
            )))
            .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    // 3. Held-out RMSE of the best models.
    {
        let p = out.join(format!("{stem}_ranking.svg"));
        let root = SVGBackend::new(&p, (720, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let top: Vec<_> = d.ranking.iter().take(10).collect();
        let xmax = d.null.cv_rmse.max(1.0) * 1.1;
        let mut ch = ChartBuilder::on(&root)
            .caption(
                "held-out RMSE (N): twin as is (top) and best models",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(260)
            .build_cartesian_2d(0.0..xmax, 0..(top.len() + 1))
            .map_err(draw_err)?;
        let labels: Vec<String> = std::iter::once("twin as is".to_string())
            .chain(top.iter().map(|m| names(&m.effects)))
            .collect();
        let nl = labels.len();
        ch.configure_mesh()
            .disable_y_mesh()
            .y_labels(nl)
            .y_label_formatter(&|y| {
                labels
                    .get(nl.saturating_sub(1 + *y))
                    .cloned()
                    .unwrap_or_default()
            })
            .draw()
            .map_err(draw_err)?;
        let vals: Vec<(f64, bool)> = std::iter::once((d.null.cv_rmse, false))
            .chain(top.iter().map(|m| (m.cv_rmse, m.admissible)))
            .collect();
        ch.draw_series(vals.iter().enumerate().map(|(k, (v, adm))| {
            let y = nl - 1 - k;
            Rectangle::new(
                [(0.0, y), (*v, y + 1)],
                if *adm {
                    GREEN.mix(0.7).filled()
                } else {
                    RED.mix(0.4).filled()
                },
            )
        }))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    // 4. Profile likelihoods (normalised to the prior range).
    {
        let p = out.join(format!("{stem}_profiles.svg"));
        let root = SVGBackend::new(&p, (720, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut ch = ChartBuilder::on(&root)
            .caption(
                "profile Δχ² over each prior range (0 = lower bound, 1 = upper)",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, 0.0..30.0)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("position in prior range")
            .y_desc("Δχ²")
            .draw()
            .map_err(draw_err)?;
        ch.draw_series(LineSeries::new(
            vec![(0.0, 3.84), (1.0, 3.84)],
            BLACK.mix(0.5),
        ))
        .map_err(draw_err)?;
        for (k, pr) in d.identifiability.profiles.iter().enumerate() {
            let col = Palette99::pick(k).to_rgba();
            let (lo, hi) = pr.effect.bounds();
            ch.draw_series(LineSeries::new(
                pr.grid
                    .iter()
                    .zip(&pr.delta_chi2)
                    .map(|(g, c)| ((g - lo) / (hi - lo), c.min(30.0))),
                col.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(pr.effect.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], col.stroke_width(2)));
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(())
}

/// `text` with its first letter upper-case (the diagnosis writes lower-case clauses).
fn sentence_case(text: &str) -> String {
    let mut cs = text.chars();
    match cs.next() {
        Some(c) => c.to_uppercase().chain(cs).collect(),
        None => String::new(),
    }
}

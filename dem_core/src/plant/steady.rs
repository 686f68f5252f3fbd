//! Steady-state operating points: run the plant at fixed setpoints past its start-up
//! transient and average the tool and hitch signals, as a field trial averages a run held at
//! one operating point. The basis of `twin predict`, of the field calibration and of the gap
//! diagnosis.

use super::{Plant, PlantConfig, PlantError, Setpoints};
use crate::digging::FreshSoil;
use serde::{Deserialize, Serialize};

/// How long to run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SteadyOptions {
    /// Shortest travel before averaging starts, m: the soil on the shovel and ahead of it
    /// builds up over at least one tool length plus the window (≈1 m for the default shovels).
    pub warmup_travel_m: f64,
    /// Longest warm-up, m. Past the shortest one the run goes on in blocks of
    /// `settle_block_m` until the draught has no trend (see `settle_tolerance`) or this
    /// travel is reached (the result then says `settled: false`). At or below
    /// `warmup_travel_m` the warm-up is that fixed travel.
    pub max_warmup_travel_m: f64,
    /// Travel per block of the settling test, m: the twin's fresh-soil tile, so every block
    /// meets the same packing.
    pub settle_block_m: f64,
    /// Shortest block, s (several vibration cycles).
    pub min_settle_block_s: f64,
    /// Blocks the settling test looks back over.
    pub settle_blocks: usize,
    /// Settled when the mean draught of the later half of the last `settle_blocks` blocks is
    /// within this fraction of the earlier half's.
    pub settle_tolerance: f64,
    /// Shortest warm-up, s (actuator and filter transients).
    pub min_warmup_s: f64,
    /// Travel averaged over, m.
    pub window_travel_m: f64,
    /// Shortest averaging window, s (several vibration cycles and PLC cycles).
    pub min_window_s: f64,
    /// Blocks the window is cut into for the spread of the mean.
    pub blocks: usize,
    /// Zone behind the rear lip where the bulk density behind the tool is measured, m
    /// (from, to); the strip must keep at least `to` of soil behind the tool.
    pub density_zone: [f64; 2],
}

impl Default for SteadyOptions {
    fn default() -> Self {
        Self {
            warmup_travel_m: 1.0,
            max_warmup_travel_m: 12.0,
            settle_block_m: 0.4,
            min_settle_block_s: 0.5,
            settle_blocks: 6,
            settle_tolerance: 0.05,
            min_warmup_s: 1.0,
            window_travel_m: 0.8,
            min_window_s: 2.0,
            blocks: 4,
            density_zone: [0.3, 0.6],
        }
    }
}

impl SteadyOptions {
    /// (warm-up, window) durations at a speed in km/h, s.
    pub fn durations(&self, speed_kmh: f64) -> (f64, f64) {
        let v = (speed_kmh / 3.6).max(1e-3);
        (
            (self.warmup_travel_m / v).max(self.min_warmup_s),
            (self.window_travel_m / v).max(self.min_window_s),
        )
    }

    /// True when the warm-up goes on until the draught settles.
    pub fn settles(&self) -> bool {
        self.max_warmup_travel_m > self.warmup_travel_m
    }

    /// Checks the options, naming the field at fault.
    pub fn validate(&self) -> Result<(), PlantError> {
        let bad = |what: &str, v: f64, want: &str| {
            Err(PlantError::Config(format!(
                "steady option {what} = {v} is not {want}"
            )))
        };
        for (what, v) in [
            ("warmup_travel_m", self.warmup_travel_m),
            ("max_warmup_travel_m", self.max_warmup_travel_m),
            ("min_warmup_s", self.min_warmup_s),
            ("min_settle_block_s", self.min_settle_block_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(what, v, "a finite value >= 0");
            }
        }
        for (what, v) in [
            ("window_travel_m", self.window_travel_m),
            ("settle_block_m", self.settle_block_m),
            ("settle_tolerance", self.settle_tolerance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, v, "a finite value > 0");
            }
        }
        if self.settles() && self.settle_blocks < 2 {
            return bad("settle_blocks", self.settle_blocks as f64, "at least 2");
        }
        Ok(())
    }
}

/// Relative change between the later and the earlier half of the last `n` block means
/// (`None` until there are `n`): the settling test's statistic.
pub fn settle_change(blocks: &[f64], n: usize) -> Option<f64> {
    if n < 2 || blocks.len() < n {
        return None;
    }
    let last = &blocks[blocks.len() - n..];
    let (early, late) = last.split_at(n / 2);
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (e, l) = (mean(early), mean(late));
    Some((l - e) / e.abs().max(1e-9))
}

/// Means over the averaging window.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteadyResult {
    /// Operating point.
    pub setpoints: Setpoints,
    /// Travel before the window, m.
    pub warmup_travel_m: f64,
    /// Whether the draught had settled by then (always true for a fixed warm-up).
    pub settled: bool,
    /// The settling test's last relative change (NaN for a fixed warm-up).
    pub settle_change: f64,
    /// Mean tool draught of each settling block after the shortest warm-up, N (full width):
    /// the approach to steady state.
    pub warmup_blocks_n: Vec<f64>,
    /// Mean tool draught (full width), N.
    pub draught_n: f64,
    /// Standard error of the draught mean from block means, N.
    pub draught_se_n: f64,
    /// Mean hitch force (tool + body effects), N.
    pub hitch_n: f64,
    /// Mean of the PLC's reported draught, N (measurement model included).
    pub plc_draught_n: f64,
    /// Mean vertical force on the tool, N (+ up).
    pub vertical_n: f64,
    /// Mean lateral force, N.
    pub lateral_n: f64,
    /// Mean torque about the pin, N m.
    pub torque_nm: f64,
    /// Drawbar power from the hitch force and speed, kW.
    pub drawbar_kw: f64,
    /// Soil moved to the rear of the shovel, kg/s (full width).
    pub translocation_kg_s: f64,
    /// The crop's share of the translocation, kg/s (0 without crop).
    #[serde(default)]
    pub crop_translocation_kg_s: f64,
    /// Plants placed in the soil by the end of the run (0 without crop).
    #[serde(default)]
    pub plants: u64,
    /// Soil taken out to make room for the plants, kg over the strip (see
    /// [`crate::digging::DiggingStrip::crop_cavity_kg`]; 0 without crop).
    #[serde(default)]
    pub crop_soil_taken_kg: f64,
    /// Soil the plants' own volume displaces, kg over the strip (0 without crop).
    #[serde(default)]
    pub crop_soil_displaced_kg: f64,
    /// Bulk density behind the tool over the dug layer, kg/m³.
    pub bulk_density_behind: f64,
    /// Bulk density of the undisturbed soil, kg/m³.
    pub bulk_density_fresh: f64,
    /// Mean particle count of the window.
    pub particles: f64,
    /// Simulated time run, s.
    pub sim_time_s: f64,
}

/// Runs one operating point to steady state on a tile and averages.
pub fn run_steady(
    config: PlantConfig,
    tile: FreshSoil,
    options: &SteadyOptions,
) -> Result<SteadyResult, PlantError> {
    crate::simulation::on_pool(|| steady_on_pool(config, tile, options))
}

fn steady_on_pool(
    config: PlantConfig,
    tile: FreshSoil,
    options: &SteadyOptions,
) -> Result<SteadyResult, PlantError> {
    options.validate()?;
    let sp = config.initial;
    let mut config = config;
    // Keep enough disturbed soil behind the tool for the density measurement.
    config.digging.behind = config.digging.behind.max(options.density_zone[1] + 0.05);
    let mut plant = Plant::new(config, tile)?;
    let (warm, window) = options.durations(sp.speed_kmh);
    plant.advance_to(warm)?;
    let v = (sp.speed_kmh / 3.6).max(1e-3);
    let (mut settled, mut change, mut warm_blocks) = (true, f64::NAN, Vec::new());
    if options.settles() {
        let block = (options.settle_block_m / v).max(options.min_settle_block_s);
        let last = (options.max_warmup_travel_m / v).max(warm);
        settled = false;
        while !settled && plant.time() + 0.5 * block <= last {
            let end = plant.time() + block;
            let (mut sum, mut n) = (0.0, 0usize);
            while plant.time() + 0.5 * plant.dt() < end {
                plant.step()?;
                sum += plant.tool_load().draught_n;
                n += 1;
            }
            warm_blocks.push(sum / n.max(1) as f64);
            if let Some(c) = settle_change(&warm_blocks, options.settle_blocks) {
                change = c;
                settled = c.abs() <= options.settle_tolerance;
            }
        }
        tracing::debug!(
            "{} Hz, {} km/h: {} after {:.1} m (change {:+.1} %), blocks {:?}",
            sp.frequency_hz,
            sp.speed_kmh,
            match (settled, change.is_finite()) {
                (true, _) => "settled",
                (false, true) => "not settled",
                (false, false) => "too few blocks to test",
            },
            plant.time() * v,
            100.0 * change,
            warm_blocks.iter().map(|b| b.round()).collect::<Vec<_>>()
        );
    }
    let warmup_travel_m = plant.time() * v;
    let nb = options.blocks.max(1);
    let mut blocks = vec![(0.0, 0usize); nb];
    let (mut d, mut h, mut vz, mut vy, mut tq, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0usize);
    let (mut plc, mut nplc) = (0.0, 0usize);
    let (mut tr, mut tr_crop, mut rho, mut np, mut nsnap) = (0.0, 0.0, 0.0, 0.0, 0usize);
    let t0 = plant.time();
    let end = t0 + window;
    let snap_every = 0.05;
    let mut next_snap = t0;
    while plant.time() + 0.5 * plant.dt() < end {
        if let Some(s) = plant.step()? {
            plc += s.draught_n;
            nplc += 1;
        }
        let l = plant.tool_load();
        d += l.draught_n;
        h += plant.hitch_force();
        vz += l.vertical_n;
        vy += l.lateral_n;
        tq += l.torque_nm;
        n += 1;
        let b = (((plant.time() - t0) / window * nb as f64) as usize).min(nb - 1);
        blocks[b].0 += l.draught_n;
        blocks[b].1 += 1;
        if plant.time() >= next_snap {
            let st = plant.strip();
            tr += st.translocation_rate();
            tr_crop += st.crop_translocation_rate();
            rho += st.mean_bulk_density_behind(options.density_zone[0], options.density_zone[1]);
            np += st.simulation().particles.len() as f64;
            nsnap += 1;
            next_snap += snap_every;
        }
    }
    let nf = n.max(1) as f64;
    let means: Vec<f64> = blocks
        .iter()
        .filter(|b| b.1 > 0)
        .map(|b| b.0 / b.1 as f64)
        .collect();
    let m = means.iter().sum::<f64>() / means.len().max(1) as f64;
    let se = if means.len() > 1 {
        (means.iter().map(|x| (x - m).powi(2)).sum::<f64>()
            / ((means.len() - 1) * means.len()) as f64)
            .sqrt()
    } else {
        f64::NAN
    };
    let hitch = h / nf;
    let ns = nsnap.max(1) as f64;
    let (taken_kg, displaced_kg) = plant.strip().crop_cavity_kg();
    Ok(SteadyResult {
        setpoints: sp,
        warmup_travel_m,
        settled,
        settle_change: change,
        warmup_blocks_n: warm_blocks,
        draught_n: d / nf,
        draught_se_n: se,
        hitch_n: hitch,
        plc_draught_n: if nplc > 0 {
            plc / nplc as f64
        } else {
            f64::NAN
        },
        vertical_n: vz / nf,
        lateral_n: vy / nf,
        torque_nm: tq / nf,
        drawbar_kw: hitch * sp.speed_kmh / 3.6 / 1000.0,
        translocation_kg_s: tr / ns,
        crop_translocation_kg_s: tr_crop / ns,
        plants: plant.strip().plants_placed(),
        crop_soil_taken_kg: taken_kg,
        crop_soil_displaced_kg: displaced_kg,
        bulk_density_behind: rho / ns,
        bulk_density_fresh: plant.strip().fresh_bulk_density(),
        particles: np / ns,
        sim_time_s: plant.time(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settle_change_compares_the_halves_of_the_last_blocks() {
        assert_eq!(settle_change(&[1.0, 2.0, 3.0], 4), None);
        // A rising start, then flat: only the last four blocks count.
        let blocks = [10.0, 20.0, 30.0, 100.0, 100.0, 102.0, 102.0];
        let c = settle_change(&blocks, 4).unwrap();
        assert!((c - 0.02).abs() < 1e-12, "{c}");
        let c = settle_change(&blocks, 6).unwrap();
        assert!((c - (102.0 + 102.0 + 100.0) / (20.0 + 30.0 + 100.0) + 1.0).abs() < 1e-12);
        // A falling draught is a change too.
        assert!(settle_change(&[110.0, 100.0], 2).unwrap() < -0.09);
    }

    #[test]
    fn bad_options_are_refused_by_name() {
        let ok = SteadyOptions::default();
        assert!(ok.validate().is_ok() && ok.settles());
        let cases: [(&str, SteadyOptions); 4] = [
            (
                "max_warmup_travel_m",
                SteadyOptions {
                    max_warmup_travel_m: f64::NAN,
                    ..ok
                },
            ),
            (
                "settle_tolerance",
                SteadyOptions {
                    settle_tolerance: 0.0,
                    ..ok
                },
            ),
            (
                "settle_blocks",
                SteadyOptions {
                    settle_blocks: 1,
                    ..ok
                },
            ),
            (
                "settle_block_m",
                SteadyOptions {
                    settle_block_m: -0.4,
                    ..ok
                },
            ),
        ];
        for (name, o) in cases {
            let e = o.validate().unwrap_err().to_string();
            assert!(e.contains(name), "{name}: {e}");
        }
        // A fixed warm-up needs no settling blocks.
        let fixed = SteadyOptions {
            max_warmup_travel_m: 0.0,
            settle_blocks: 0,
            ..ok
        };
        assert!(fixed.validate().is_ok() && !fixed.settles());
    }
}

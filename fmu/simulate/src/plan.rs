//! One run resolved against a [`Coupling`]: value references, buffers, the time grid, and the
//! exchange loop ([`crate::master`] documents its call order).

use fmi_host::description::{Causality, ScalarType, Variability};
use fmi_host::{Instance, Record};

use crate::error::SimError;
use crate::inputs::InputTable;
use crate::master::{Cached, Coupling, Flow, Observer, Run};
use crate::names::{Side, Var};

/// Where an input's value comes from.
#[derive(Clone, Copy, Debug)]
enum Src {
    /// An entry of the plant's phase-1 read.
    Plant(usize),
    /// An entry of the controller's phase-3 read.
    Controller(usize),
    /// A column of the input table.
    Table(usize),
}

/// Where a recorded value is read.
#[derive(Clone, Copy, Debug)]
enum Rec {
    Real(Side, usize),
    Int(Side, usize),
    Bool(Side, usize),
}

/// Per-FMU buffers: value references and values of each call the loop makes.
#[derive(Default)]
struct Calls {
    /// Inputs set (Real).
    set_vr: Vec<u32>,
    set_src: Vec<Src>,
    /// Reals read: the controller's at phase 3 (connection sources, then recorded); the
    /// plant's at phase 1 (connection sources) and phase 5 (recorded).
    get_vr: Vec<u32>,
    rec_vr: Vec<u32>,
    int_vr: Vec<u32>,
    bool_vr: Vec<u32>,
}

/// A run resolved against the coupling: value references, buffers and the time grid.
pub(crate) struct Plan<'r> {
    pub(crate) h: f64,
    pub(crate) t0: f64,
    /// Full steps.
    n: usize,
    /// A last, shorter step to the stop time (when the horizon is no multiple of h).
    last: Option<f64>,
    pub(crate) stop: f64,
    pub(crate) start: [Vec<(Var, f64)>; 2],
    calls: [Calls; 2],
    table: Option<&'r InputTable>,
    columns: Vec<String>,
    rec: Vec<Rec>,
}

fn idx(side: Side) -> usize {
    match side {
        Side::Controller => 0,
        Side::Plant => 1,
    }
}

impl<'r> Plan<'r> {
    pub(crate) fn new(c: &Coupling, run: &'r Run) -> Result<Plan<'r>, SimError> {
        let names = c.names();
        let h = c.step(run)?;
        let stop = c.stop_time(run)?;
        let t0 = run.start_time;
        if !(h.is_finite() && h > 0.0) {
            return Err(SimError::Usage(format!(
                "step {h}: must be positive and finite"
            )));
        }
        if !(t0.is_finite() && stop.is_finite() && stop >= t0) {
            return Err(SimError::Usage(format!(
                "stop time {stop}: must be finite and not before the start time {t0}"
            )));
        }
        let ratio = (stop - t0) / h;
        let (n, last) = if (ratio - ratio.round()).abs() <= 1e-9 * ratio.max(1.0) {
            (ratio.round() as usize, None)
        } else {
            let n = ratio.floor() as usize;
            let short = stop - (t0 + n as f64 * h);
            for side in [Side::Controller, Side::Plant] {
                let md = &c.fmu(side).description;
                if !md.variable_steps {
                    return Err(SimError::Usage(format!(
                        "the horizon {t0}..{stop} s is no multiple of the step {h} s, and the {side} \
                         ({}) cannot handle variable communication steps: choose a stop time \
                         that is a multiple of the step",
                        md.model_name
                    )));
                }
            }
            (n, Some(short))
        };

        // Start values.
        let mut start: [Vec<(Var, f64)>; 2] = [Vec::new(), Vec::new()];
        for (name, x) in &run.start_values {
            let v = names.resolve(name)?;
            let settable = match v.var.causality {
                Causality::Parameter => v.var.variability != Variability::Constant,
                Causality::Input => true,
                _ => false,
            };
            if !settable {
                return Err(SimError::Causality(format!(
                    "{name}: an {} of the {}; start values are for parameters and inputs",
                    v.var.causality.xml_name(),
                    v.side
                )));
            }
            match v.var.scalar_type {
                ScalarType::Real => {}
                ScalarType::Integer if x.fract() == 0.0 && x.abs() <= i32::MAX as f64 => {}
                ScalarType::Boolean if *x == 0.0 || *x == 1.0 => {}
                k @ (ScalarType::Integer | ScalarType::Boolean) => {
                    return Err(SimError::Usage(format!(
                        "{name} = {x}: {} is {} (give {})",
                        v.qualified(),
                        k.xml_name(),
                        if k == ScalarType::Integer {
                            "a whole number"
                        } else {
                            "true, false, 1 or 0"
                        }
                    )))
                }
                k => {
                    return Err(SimError::Causality(format!(
                        "{name}: a {} variable; start values are numbers",
                        k.xml_name()
                    )))
                }
            }
            start[idx(v.side)].push((v, *x));
        }

        // Inputs: connections, then the table.
        let mut calls: [Calls; 2] = [Calls::default(), Calls::default()];
        for k in c.connections() {
            let from = idx(k.from.side);
            let at = calls[from].get_vr.len();
            calls[from].get_vr.push(k.from.var.value_reference);
            let src = match k.from.side {
                Side::Plant => Src::Plant(at),
                Side::Controller => Src::Controller(at),
            };
            let to = &mut calls[idx(k.to.side)];
            to.set_vr.push(k.to.var.value_reference);
            to.set_src.push(src);
        }
        let table = run.inputs.as_ref();
        if let Some(t) = table {
            for (col, (name, _)) in t.columns.iter().enumerate() {
                let v = names.resolve(name).map_err(|e| {
                    SimError::InputFile(format!(
                        "{}: column {name} is not a variable: {e}",
                        t.source
                    ))
                })?;
                if !v.is(Causality::Input) || v.var.scalar_type != ScalarType::Real {
                    return Err(SimError::Causality(format!(
                        "{}: column {name}: {} is a {} {}, and the input file sets Real inputs",
                        t.source,
                        v.qualified(),
                        v.var.scalar_type.xml_name(),
                        v.var.causality.xml_name()
                    )));
                }
                if let Some(k) = c.connections().iter().find(|k| k.to == v) {
                    return Err(SimError::Causality(format!(
                        "{}: column {name}: {} is already set by the connection {k}",
                        t.source,
                        v.qualified()
                    )));
                }
                let to = &mut calls[idx(v.side)];
                to.set_vr.push(v.var.value_reference);
                to.set_src.push(Src::Table(col));
            }
        }

        // Recorded variables: the controller's Reals come with its phase-3 read.
        let outputs = c.outputs(run)?;
        let mut rec = Vec::with_capacity(outputs.len());
        for v in &outputs {
            let k = &mut calls[idx(v.side)];
            rec.push(match (v.var.scalar_type, v.side) {
                (ScalarType::Real, Side::Controller) => {
                    k.get_vr.push(v.var.value_reference);
                    Rec::Real(v.side, k.get_vr.len() - 1)
                }
                (ScalarType::Real, Side::Plant) => {
                    k.rec_vr.push(v.var.value_reference);
                    Rec::Real(v.side, k.rec_vr.len() - 1)
                }
                (ScalarType::Integer, _) => {
                    k.int_vr.push(v.var.value_reference);
                    Rec::Int(v.side, k.int_vr.len() - 1)
                }
                _ => {
                    k.bool_vr.push(v.var.value_reference);
                    Rec::Bool(v.side, k.bool_vr.len() - 1)
                }
            });
        }
        Ok(Plan {
            h,
            t0,
            n,
            last,
            stop,
            start,
            calls,
            table,
            columns: outputs.iter().map(Var::qualified).collect(),
            rec,
        })
    }

    /// An initialised instance of `side`: the cached one restored to its state after
    /// instantiation, or a new one (its state saved when `reuse` and the FMU can); and, when
    /// it may be kept for the next run, what it logged when instantiated.
    #[allow(clippy::type_complexity)]
    fn instance<'f>(
        &self,
        c: &'f Coupling,
        side: Side,
        log: &mut Vec<(Side, Record)>,
        cached: Option<Cached<'f>>,
        reuse: bool,
    ) -> Result<(Instance<'f>, Option<Vec<Record>>), SimError> {
        let fmu = c.fmu(side);
        let restored = cached.and_then(|mut k| {
            (k.inst.try_restore_state() == fmi_host::OK).then(|| {
                k.inst.log.clear();
                (k.inst, k.init_log)
            })
        });
        let (mut inst, init_log, keep) = match restored {
            Some((inst, init_log)) => (inst, init_log, true),
            None => {
                let mut inst = Instance::instantiate(fmu, side.prefix())
                    .map_err(|e| SimError::FmuCall(format!("the {side}: {e}")))?;
                let init_log = inst.log.all();
                let keep = reuse
                    && fmu.description.can_get_and_set_state
                    && inst.try_save_state() == fmi_host::OK;
                inst.log.clear();
                (inst, init_log, keep)
            }
        };
        log.extend(init_log.iter().cloned().map(|r| (side, r)));
        let fail = |inst: &Instance<'_>, what: String, s: u32| {
            SimError::FmuCall(format!(
                "the {side} ({}): {what} returned {}{}",
                fmu.model_identifier,
                fmu.status_name(s),
                messages(inst)
            ))
        };
        let ok = |s: u32| s <= fmi_host::WARNING;
        let s = inst.setup_experiment(self.t0, None);
        if !ok(s) {
            return Err(fail(
                &inst,
                fmu.function_name("fmi2SetupExperiment").into(),
                s,
            ));
        }
        let s = inst.enter_initialization_mode();
        if !ok(s) {
            return Err(fail(
                &inst,
                fmu.function_name("fmi2EnterInitializationMode").into(),
                s,
            ));
        }
        for (v, x) in &self.start[idx(side)] {
            let vr = [v.var.value_reference];
            let s = match v.var.scalar_type {
                ScalarType::Integer => inst.set_integer(&vr, &[*x as i32]),
                ScalarType::Boolean => inst.set_boolean(&vr, &[*x as i32]),
                _ => inst.set_real(&vr, &[*x]),
            };
            if !ok(s) {
                return Err(fail(&inst, format!("setting {} = {x}", v.qualified()), s));
            }
        }
        let s = inst.exit_initialization_mode();
        if !ok(s) {
            return Err(fail(
                &inst,
                fmu.function_name("fmi2ExitInitializationMode").into(),
                s,
            ));
        }
        log.extend(inst.log.all().into_iter().map(|r| (side, r)));
        inst.log.clear();
        Ok((inst, keep.then_some(init_log)))
    }

    pub(crate) fn simulate<'f>(
        &self,
        c: &'f Coupling,
        observer: &mut dyn Observer,
        log: &mut Vec<(Side, Record)>,
        cache: &mut [Option<Cached<'f>>; 2],
        reuse: bool,
    ) -> Result<(usize, bool), SimError> {
        let (mut ctrl, c_init) = self.instance(c, Side::Controller, log, cache[0].take(), reuse)?;
        let (mut plant, p_init) = match self.instance(c, Side::Plant, log, cache[1].take(), reuse) {
            Ok(p) => p,
            Err(e) => {
                log.extend(ctrl.log.all().into_iter().map(|r| (Side::Controller, r)));
                return Err(e);
            }
        };
        let result = self.exchange_loop(&mut ctrl, &mut plant, observer);
        log.extend(ctrl.log.all().into_iter().map(|r| (Side::Controller, r)));
        log.extend(plant.log.all().into_iter().map(|r| (Side::Plant, r)));
        if result.is_ok() {
            // Kept for the next run (restored then); a failed run's instances are freed.
            for (slot, inst, init) in [(0, ctrl, c_init), (1, plant, p_init)] {
                if let Some(init_log) = init {
                    cache[slot] = Some(Cached { inst, init_log });
                }
            }
        }
        result
    }

    fn exchange_loop<'f>(
        &self,
        ctrl: &mut Instance<'f>,
        plant: &mut Instance<'f>,
        observer: &mut dyn Observer,
    ) -> Result<(usize, bool), SimError> {
        let [cc, pc] = &self.calls;
        let mut c_get = vec![0.0; cc.get_vr.len()];
        let mut p_get = vec![0.0; pc.get_vr.len()];
        let mut p_rec = vec![0.0; pc.rec_vr.len()];
        let mut c_set = vec![0.0; cc.set_vr.len()];
        let mut p_set = vec![0.0; pc.set_vr.len()];
        let mut ints = [vec![0i32; cc.int_vr.len()], vec![0i32; pc.int_vr.len()]];
        let mut bools = [vec![0i32; cc.bool_vr.len()], vec![0i32; pc.bool_vr.len()]];
        let mut row = vec![0.0; self.rec.len()];
        let mut cursor = 0usize;
        observer.start(&self.columns)?;
        let total = self.n + usize::from(self.last.is_some());
        let call = |side: Side, inst: &Instance<'_>, what: &'static str, t: f64, s: u32| {
            if s <= fmi_host::WARNING {
                Ok(())
            } else {
                Err(SimError::FmuCall(format!(
                    "the {side} ({}): {} at t = {t} s returned {}{}",
                    inst.fmu().model_identifier,
                    inst.fmu().function_name(what),
                    inst.fmu().status_name(s),
                    messages(inst)
                )))
            }
        };
        for k in 0..=total {
            let t = if k == total && self.last.is_some() {
                self.stop
            } else {
                self.t0 + k as f64 * self.h
            };
            let row_in = self.table.map(|tb| tb.row_at(t, &mut cursor));
            let fill = |vals: &mut [f64], srcs: &[Src], p_get: &[f64], c_get: &[f64]| {
                for (v, s) in vals.iter_mut().zip(srcs) {
                    *v = match *s {
                        Src::Plant(i) => p_get[i],
                        Src::Controller(i) => c_get[i],
                        Src::Table(col) => match (self.table, row_in) {
                            (Some(tb), Some(r)) => tb.columns[col].1[r],
                            _ => unreachable!("a table source without a table"),
                        },
                    };
                }
            };
            // 1. the plant's outputs that feed the controller.
            if !p_get.is_empty() {
                let s = plant.get_real(&pc.get_vr, &mut p_get);
                call(Side::Plant, plant, "fmi2GetReal", t, s)?;
            }
            // 2. the controller's inputs.
            if !c_set.is_empty() {
                fill(&mut c_set, &cc.set_src, &p_get, &c_get);
                let s = ctrl.set_real(&cc.set_vr, &c_set);
                call(Side::Controller, ctrl, "fmi2SetReal", t, s)?;
            }
            // 3. the controller's outputs.
            if !c_get.is_empty() {
                let s = ctrl.get_real(&cc.get_vr, &mut c_get);
                call(Side::Controller, ctrl, "fmi2GetReal", t, s)?;
            }
            // 4. the plant's inputs.
            if !p_set.is_empty() {
                fill(&mut p_set, &pc.set_src, &p_get, &c_get);
                let s = plant.set_real(&pc.set_vr, &p_set);
                call(Side::Plant, plant, "fmi2SetReal", t, s)?;
            }
            // 5. record.
            if !p_rec.is_empty() {
                let s = plant.get_real(&pc.rec_vr, &mut p_rec);
                call(Side::Plant, plant, "fmi2GetReal", t, s)?;
            }
            for (side, inst) in [(Side::Controller, &mut *ctrl), (Side::Plant, &mut *plant)] {
                let (s, k) = (idx(side), &self.calls[idx(side)]);
                if !k.int_vr.is_empty() {
                    let st = inst.get_integer(&k.int_vr, &mut ints[s]);
                    call(side, inst, "fmi2GetInteger", t, st)?;
                }
                if !k.bool_vr.is_empty() {
                    let st = inst.get_boolean(&k.bool_vr, &mut bools[s]);
                    call(side, inst, "fmi2GetBoolean", t, st)?;
                }
            }
            for (x, r) in row.iter_mut().zip(&self.rec) {
                *x = match *r {
                    Rec::Real(Side::Controller, i) => c_get[i],
                    Rec::Real(Side::Plant, i) => p_rec[i],
                    Rec::Int(s, i) => f64::from(ints[idx(s)][i]),
                    Rec::Bool(s, i) => f64::from(bools[idx(s)][i]),
                };
            }
            let end = k == total;
            if observer.point(t, &row, end)? == Flow::Stop && !end {
                return Ok((k + 1, true));
            }
            if end {
                break;
            }
            // 6. step both.
            let h = if k == self.n {
                self.last.unwrap_or(self.h)
            } else {
                self.h
            };
            for (side, inst) in [(Side::Controller, &mut *ctrl), (Side::Plant, &mut *plant)] {
                let s = inst.do_step(t, h);
                if s > fmi_host::WARNING {
                    return Err(SimError::StepRefused {
                        side,
                        t,
                        h,
                        status: inst.fmu().status_name(s),
                        log: messages(inst).trim_start_matches(": ").to_string(),
                        points: k + 1,
                    });
                }
            }
        }
        Ok((total + 1, false))
    }
}

/// `: message; message` of what an instance logged at fmi2Warning or above (empty if none).
fn messages(inst: &Instance<'_>) -> String {
    let m: Vec<String> = inst
        .log
        .all()
        .into_iter()
        .filter(|r| r.status >= fmi_host::WARNING)
        .map(|r| r.message)
        .collect();
    if m.is_empty() {
        String::new()
    } else {
        format!(": {}", m.join("; "))
    }
}

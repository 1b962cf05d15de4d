//! Layer tests with a scripted model, driving [`Instance`] directly.

use model_description::{Variability, Variable, VariableTable};

use crate::instance::{Instance, Status};
use crate::logger::Logger;
use crate::model::{InstantiateContext, Model, ModelError, ModelResult};
use crate::state::{Call, State};

/// What the scripted model does on its next call of each kind.
#[derive(Default, Clone)]
struct Script {
    exit_init: Option<ModelError>,
    step: Option<ModelError>,
    set: Option<ModelError>,
    restore: Option<ModelError>,
}

struct Scripted {
    table: VariableTable,
    x: f64,
    k: f64,
    steps: u32,
    script: Script,
}

impl Model for Scripted {
    fn instantiate(_ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        let mut table = VariableTable::new();
        table
            .add(Variable::real_input("x", 0, 0.0))
            .map_err(|e| e.to_string())?;
        table
            .add(Variable::real_output("y", 1))
            .map_err(|e| e.to_string())?;
        table
            .add(Variable::real_parameter("k", 2, Variability::Tunable, 1.0).with_max(10.0))
            .map_err(|e| e.to_string())?;
        Ok(Scripted {
            table,
            x: 0.0,
            k: 1.0,
            steps: 0,
            script: Script::default(),
        })
    }
    fn variables(&self) -> &VariableTable {
        &self.table
    }
    fn exit_initialization(&mut self) -> ModelResult<()> {
        self.script.exit_init.take().map_or(Ok(()), Err)
    }
    fn get_real(&mut self, vr: u32) -> f64 {
        match vr {
            0 => self.x,
            1 => self.k * self.x + self.steps as f64,
            _ => self.k,
        }
    }
    fn set_real(&mut self, vr: u32, v: f64) -> ModelResult<()> {
        if let Some(e) = self.script.set.take() {
            return Err(e);
        }
        match vr {
            0 => self.x = v,
            _ => self.k = v,
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> ModelResult<()> {
        if let Some(e) = self.script.step.take() {
            return Err(e);
        }
        self.steps += 1;
        Ok(())
    }
    fn save_state(&self, out: &mut Vec<u8>) {
        for v in [self.x, self.k, self.steps as f64] {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    fn restore_state(&mut self, b: &[u8]) -> ModelResult<()> {
        if let Some(e) = self.script.restore.take() {
            return Err(e);
        }
        if b.len() != 24 {
            return Err("bad length".into());
        }
        let f = |i: usize| f64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
        self.x = f(0);
        self.k = f(1);
        self.steps = f(2) as u32;
        Ok(())
    }
}

fn logger() -> Logger {
    Logger::new(
        fmi_sys::fmi2::logger::callback_logger_handler,
        std::ptr::null_mut(),
        "t",
        &[],
        false,
    )
}

fn instance() -> Instance<Scripted> {
    Instance::new("t", "guid", None, logger()).expect("instantiates")
}

fn ready() -> Instance<Scripted> {
    let mut i = instance();
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    assert_eq!(i.state(), State::StepComplete);
    i
}

fn script(i: &mut Instance<Scripted>) -> &mut Script {
    &mut i.model_mut().script
}

#[test]
fn legal_sequence() {
    let mut i = ready();
    assert_eq!(i.set_real(&[0, 2], &[2.0, 3.0]), Status::Ok);
    let mut y = [0.0];
    assert_eq!(i.get_real(&[1], &mut y), Status::Ok);
    assert_eq!(y[0], 6.0);
    assert_eq!(i.do_step(0.0, 0.5, false), Status::Ok);
    assert_eq!(i.time(), 0.5);
    assert_eq!(i.terminate(), Status::Ok);
    assert_eq!(i.state(), State::Terminated);
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!(i.state(), State::Instantiated);
    assert_eq!(i.time(), 0.0);
}

#[test]
fn model_error_in_exit_initialization_enters_error_state() {
    let mut i = instance();
    i.enter_initialization_mode();
    script(&mut i).exit_init = Some(ModelError::Error("bad parameter".into()));
    assert_eq!(i.exit_initialization_mode(), Status::Error);
    assert_eq!(i.state(), State::Error);
    let mut y = [0.0];
    assert_eq!(i.get_real(&[1], &mut y), Status::Ok, "debug reads allowed");
    assert_eq!(i.do_step(0.0, 0.1, false), Status::Error);
    assert_eq!(i.terminate(), Status::Error);
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!(i.state(), State::Instantiated);
}

#[test]
fn step_outcomes_move_the_state_machine() {
    let cases = [
        (
            ModelError::Discard("d".into()),
            Status::Discard,
            State::StepFailed,
            false,
        ),
        (
            ModelError::Terminate("t".into()),
            Status::Discard,
            State::StepFailed,
            true,
        ),
        (
            ModelError::Error("e".into()),
            Status::Error,
            State::Error,
            false,
        ),
        (
            ModelError::Fatal("f".into()),
            Status::Fatal,
            State::Fatal,
            false,
        ),
    ];
    for (err, status, state, terminated) in cases {
        let mut i = ready();
        assert_eq!(i.do_step(0.0, 0.1, false), Status::Ok);
        script(&mut i).step = Some(err);
        assert_eq!(i.do_step(0.1, 0.1, false), status);
        assert_eq!(i.state(), state);
        assert_eq!(i.time(), 0.1, "time stays at the last successful point");
        if state == State::StepFailed {
            assert_eq!(i.get_boolean_status(3), Ok(terminated));
            assert_eq!(i.get_real_status(2), Ok(0.1));
            assert_eq!(i.terminate(), Status::Ok);
        }
        if state == State::Fatal {
            let mut y = [0.0];
            assert_eq!(i.get_real(&[1], &mut y), Status::Fatal);
            assert_eq!(i.reset(), Status::Fatal);
        }
    }
}

#[test]
fn model_error_in_setter_keeps_state() {
    let mut i = ready();
    script(&mut i).set = Some(ModelError::Error("no".into()));
    assert_eq!(i.set_real(&[0], &[1.0]), Status::Error);
    assert_eq!(i.state(), State::StepComplete);
    assert_eq!(i.set_real(&[0], &[1.0]), Status::Ok);
}

#[test]
fn parameter_bounds_are_enforced() {
    let mut i = ready();
    assert_eq!(i.set_real(&[2], &[11.0]), Status::Error);
    assert_eq!(i.set_real(&[2], &[10.0]), Status::Ok);
}

#[test]
fn refused_restore_changes_nothing() {
    let mut i = ready();
    i.do_step(0.0, 0.25, false);
    let mut blob = Vec::new();
    assert_eq!(i.save_state(Call::GetFMUstate, &mut blob), Status::Ok);
    i.do_step(0.25, 0.25, false);
    script(&mut i).restore = Some(ModelError::Error("nope".into()));
    assert_eq!(i.restore_state(&blob), Status::Error);
    assert_eq!(i.time(), 0.5);
    assert_eq!(i.state(), State::StepComplete);
    assert_eq!(i.restore_state(&blob), Status::Ok);
    assert_eq!(i.time(), 0.25);
    let mut bad = blob.clone();
    bad[HALF] ^= 1;
    assert_eq!(i.restore_state(&bad), Status::Error);
    assert_eq!(i.time(), 0.25);
}

const HALF: usize = 40;

#[test]
fn restore_across_states() {
    let mut i = instance();
    let mut blob = Vec::new();
    assert_eq!(i.save_state(Call::GetFMUstate, &mut blob), Status::Ok);
    let mut j = ready();
    j.do_step(0.0, 1.0, false);
    j.terminate();
    assert_eq!(j.restore_state(&blob), Status::Ok);
    assert_eq!(j.state(), State::Instantiated);
    assert_eq!(j.setup_experiment(None, 0.0, None), Status::Ok);
}

/// A model whose two inputs are input cells ([`Model::input_cell`]) and whose parameter is set
/// through `set_real`.
struct Celled {
    table: VariableTable,
    cells: [f64; 2],
    k: f64,
    written: u32,
    set_calls: u32,
}

impl Model for Celled {
    fn instantiate(_ctx: &InstantiateContext<'_>) -> ModelResult<Self> {
        let mut table = VariableTable::new();
        for (name, vr) in [("a", 0), ("b", 1)] {
            table
                .add(Variable::real_input(name, vr, 0.0))
                .map_err(|e| e.to_string())?;
        }
        table
            .add(Variable::real_parameter("k", 2, Variability::Tunable, 1.0).with_max(10.0))
            .map_err(|e| e.to_string())?;
        Ok(Celled {
            table,
            cells: [0.0; 2],
            k: 1.0,
            written: 0,
            set_calls: 0,
        })
    }
    fn variables(&self) -> &VariableTable {
        &self.table
    }
    fn get_real(&mut self, vr: u32) -> f64 {
        match vr {
            0 | 1 => self.cells[vr as usize],
            _ => self.k,
        }
    }
    fn set_real(&mut self, vr: u32, v: f64) -> ModelResult<()> {
        self.set_calls += 1;
        match vr {
            0 | 1 => self.cells[vr as usize] = v,
            _ => self.k = v,
        }
        Ok(())
    }
    fn input_cell(&self, vr: u32) -> Option<usize> {
        (vr < 2).then_some(vr as usize)
    }
    fn input_cells(&mut self) -> &mut [f64] {
        &mut self.cells
    }
    fn inputs_written(&mut self) {
        self.written += 1;
    }
    fn do_step(&mut self, _t: f64, _h: f64) -> ModelResult<()> {
        Ok(())
    }
    fn save_state(&self, _out: &mut Vec<u8>) {}
    fn restore_state(&mut self, _b: &[u8]) -> ModelResult<()> {
        Ok(())
    }
}

#[test]
fn input_cells_are_written_by_the_layer_checked_first_and_the_model_told_once() {
    let mut i: Instance<Celled> = Instance::new("t", "guid", None, logger()).expect("instantiates");
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
    let seen = |i: &mut Instance<Celled>| {
        let m = i.model_mut();
        (m.cells, m.k, m.written, m.set_calls)
    };
    assert_eq!(i.set_real(&[0, 1], &[1.0, 2.0]), Status::Ok);
    assert_eq!(seen(&mut i), ([1.0, 2.0], 1.0, 1, 0));
    // The same bits again: nothing changed, the model is not told.
    assert_eq!(i.set_real(&[1, 0], &[2.0, 1.0]), Status::Ok);
    assert_eq!(seen(&mut i), ([1.0, 2.0], 1.0, 1, 0));
    // A refused value anywhere in the batch: no cell is written.
    assert_eq!(i.set_real(&[0, 2], &[5.0, 20.0]), Status::Error);
    assert_eq!(i.set_real(&[1, 0], &[3.0, f64::NAN]), Status::Error);
    assert_eq!(i.set_real(&[0, 7], &[5.0, 1.0]), Status::Error);
    assert_eq!(seen(&mut i), ([1.0, 2.0], 1.0, 1, 0));
    // A batch with a variable the model may refuse goes through set_real, cells included.
    assert_eq!(i.set_real(&[1, 2], &[3.0, 4.0]), Status::Ok);
    assert_eq!(seen(&mut i), ([1.0, 3.0], 4.0, 1, 2));
    assert_eq!(i.get_real(&[0, 1, 2], &mut [0.0; 3]), Status::Ok);
}

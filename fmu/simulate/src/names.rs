//! Variables of the two FMUs as a user names them: `plant.y[1]`, `controller.setpoint[2]`, or
//! a bare name that only one of the FMUs has.

use std::fmt;

use fmi_host::description::{Causality, ModelDescription, Variable};

use crate::error::SimError;

/// One of the two FMUs of the loop.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The controller FMU.
    Controller,
    /// The plant FMU.
    Plant,
}

impl Side {
    /// `controller` or `plant`: the prefix of a qualified name.
    pub fn prefix(self) -> &'static str {
        match self {
            Side::Controller => "controller",
            Side::Plant => "plant",
        }
    }

    /// The other FMU.
    pub fn other(self) -> Side {
        match self {
            Side::Controller => Side::Plant,
            Side::Plant => Side::Controller,
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.prefix())
    }
}

/// A resolved variable: which FMU, and its description.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// The FMU it belongs to.
    pub side: Side,
    /// Its description (name, value reference, type, causality).
    pub var: Variable,
}

impl Var {
    /// `plant.y[1]`: the qualified name, as in the output file's header.
    pub fn qualified(&self) -> String {
        format!("{}.{}", self.side, self.var.name)
    }

    /// Whether its causality is `c`.
    pub fn is(&self, c: Causality) -> bool {
        self.var.causality == c
    }
}

/// The two model descriptions, to resolve names against.
#[derive(Clone, Copy)]
pub struct Names<'a> {
    /// The controller's description.
    pub controller: &'a ModelDescription,
    /// The plant's description.
    pub plant: &'a ModelDescription,
}

impl<'a> Names<'a> {
    /// The description of one FMU.
    pub fn of(&self, side: Side) -> &'a ModelDescription {
        match side {
            Side::Controller => self.controller,
            Side::Plant => self.plant,
        }
    }

    fn lookup(&self, side: Side, name: &str) -> Option<Var> {
        self.of(side).variable(name).map(|v| Var {
            side,
            var: v.clone(),
        })
    }

    /// The variable `name` names: `controller.NAME` or `plant.NAME`, or a bare `NAME` that one
    /// FMU only has. An error names the variable and both FMUs.
    pub fn resolve(&self, name: &str) -> Result<Var, SimError> {
        for side in [Side::Controller, Side::Plant] {
            if let Some(bare) = name
                .strip_prefix(side.prefix())
                .and_then(|r| r.strip_prefix('.'))
            {
                if let Some(v) = self.lookup(side, bare) {
                    return Ok(v);
                }
                // A bare name that happens to start with "plant." is still looked up whole.
                if self.lookup(Side::Controller, name).is_none()
                    && self.lookup(Side::Plant, name).is_none()
                {
                    return Err(SimError::UnknownVariable(format!(
                        "{name}: the {side} FMU ({}) has no variable {bare}",
                        self.of(side).model_name
                    )));
                }
            }
        }
        match (
            self.lookup(Side::Controller, name),
            self.lookup(Side::Plant, name),
        ) {
            (Some(v), None) | (None, Some(v)) => Ok(v),
            (Some(_), Some(_)) => Err(SimError::UnknownVariable(format!(
                "{name}: both FMUs have a variable {name}: write controller.{name} or plant.{name}"
            ))),
            (None, None) => Err(SimError::UnknownVariable(format!(
                "{name}: neither the controller ({}) nor the plant ({}) has a variable {name}",
                self.controller.model_name, self.plant.model_name
            ))),
        }
    }

    /// Every variable of `side` with causality `c`, in document order.
    pub fn with_causality(&self, side: Side, c: Causality) -> Vec<Var> {
        self.of(side)
            .variables
            .iter()
            .filter(|v| v.causality == c)
            .map(|v| Var {
                side,
                var: v.clone(),
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn md(model: &str, vars: &[(&str, &str)]) -> ModelDescription {
        let body: String = vars
            .iter()
            .enumerate()
            .map(|(i, (n, c))| {
                format!(r#"<ScalarVariable name="{n}" valueReference="{i}" causality="{c}"><Real start="0"/></ScalarVariable>"#)
            })
            .collect();
        ModelDescription::parse(&format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="g"><CoSimulation modelIdentifier="{model}"/><ModelVariables>{body}</ModelVariables><ModelStructure/></fmiModelDescription>"#
        ))
        .unwrap()
    }

    #[test]
    fn names_resolve_with_and_without_prefix() {
        let c = md(
            "ctl",
            &[("y[1]", "input"), ("u[1]", "output"), ("Kp", "parameter")],
        );
        let p = md(
            "pl",
            &[("u[1]", "input"), ("y[1]", "output"), ("sub.x", "local")],
        );
        let n = Names {
            controller: &c,
            plant: &p,
        };
        assert_eq!(n.resolve("plant.y[1]").unwrap().qualified(), "plant.y[1]");
        assert_eq!(n.resolve("Kp").unwrap().side, Side::Controller);
        assert_eq!(n.resolve("sub.x").unwrap().side, Side::Plant);
        let e = n.resolve("u[1]").unwrap_err().to_string();
        assert!(e.contains("controller.u[1] or plant.u[1]"), "{e}");
        let e = n.resolve("plant.Kp").unwrap_err().to_string();
        assert_eq!(e, "plant.Kp: the plant FMU (pl) has no variable Kp");
        let e = n.resolve("nope").unwrap_err();
        assert_eq!(e.exit_code(), crate::error::exit::UNKNOWN_VARIABLE);
        assert!(e
            .to_string()
            .contains("neither the controller (ctl) nor the plant (pl)"));
        assert_eq!(n.with_causality(Side::Plant, Causality::Output).len(), 1);
    }
}

//! A model's variables together with what each one stands for in the model: how every FMU of
//! the project declares its variables (the place of a Reference FMU's `config.h`).

use crate::variable::{TableError, Variable, VariableTable};

/// A binding that names its variable: the one place a model writes its variables' names, so
/// that every tool that reads or writes one asks the binding instead of spelling it out.
pub trait Named {
    /// The variable's name in the model description, e.g. `u[2]`.
    fn name(&self) -> String;
}

/// A variable table and, for every variable, the model's own name for it: `B` is the model's
/// binding, usually an enum carrying the channel index. Value references are handed out here,
/// densely from 0 in the order of declaration, so that no model counts them by hand and a
/// binding's value reference is looked up, never written down.
#[derive(Clone, Debug)]
pub struct Declared<B> {
    table: VariableTable,
    /// `bindings[vr]` for every value reference.
    bindings: Vec<B>,
}

impl<B> Default for Declared<B> {
    fn default() -> Self {
        Self {
            table: VariableTable::new(),
            bindings: Vec::new(),
        }
    }
}

impl<B: Copy + PartialEq> Declared<B> {
    /// No variables yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declare `var` as standing for `binding`; its value reference is the next free one
    /// (whatever `var` carried is replaced) and is returned.
    pub fn declare(&mut self, binding: B, mut var: Variable) -> Result<u32, TableError> {
        let vr = u32::try_from(self.bindings.len()).expect("fewer than 2^32 variables");
        var.value_reference = vr;
        self.table.add(var)?;
        self.bindings.push(binding);
        Ok(vr)
    }

    /// [`Declared::declare`] for tables built from the model's own code, where a clash of names
    /// is a bug of that code (every name is made from a distinct binding).
    pub fn add(&mut self, binding: B, var: Variable) -> u32 {
        let name = var.name.clone();
        self.declare(binding, var)
            .unwrap_or_else(|e| panic!("variable {name} of the model's own table: {e}"))
    }

    /// [`Declared::add`] of a variable its binding names (whatever name `var` carried is
    /// replaced).
    pub fn add_named(&mut self, binding: B, mut var: Variable) -> u32
    where
        B: Named,
    {
        var.name = binding.name();
        self.add(binding, var)
    }

    /// The variable table (what modelDescription.xml lists).
    pub fn table(&self) -> &VariableTable {
        &self.table
    }

    /// The table, to declare dependencies once every variable is in.
    pub fn table_mut(&mut self) -> &mut VariableTable {
        &mut self.table
    }

    /// What value reference `vr` stands for (value references are unique across types).
    pub fn binding(&self, vr: u32) -> Option<B> {
        self.bindings.get(vr as usize).copied()
    }

    /// The value reference of `binding`, if it was declared.
    pub fn vr(&self, binding: B) -> Option<u32> {
        self.bindings
            .iter()
            .position(|&b| b == binding)
            .map(|i| i as u32)
    }

    /// Every binding, indexed by value reference.
    pub fn bindings(&self) -> &[B] {
        &self.bindings
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variable::Variability;

    #[derive(Clone, Copy, Debug, PartialEq)]
    enum B {
        In(usize),
        Gain,
    }

    #[test]
    fn value_references_are_dense_in_declaration_order_and_looked_up_both_ways() {
        let mut d = Declared::new();
        assert_eq!(d.add(B::In(0), Variable::real_input("y[1]", 77, 0.0)), 0);
        assert_eq!(d.add(B::In(1), Variable::real_input("y[2]", 77, 0.0)), 1);
        let g = Variable::real_parameter("gain", 5, Variability::Tunable, 1.0);
        assert_eq!(d.add(B::Gain, g), 2);
        assert_eq!(d.binding(1), Some(B::In(1)));
        assert_eq!(d.binding(3), None);
        assert_eq!(d.vr(B::Gain), Some(2));
        assert_eq!(d.vr(B::In(2)), None);
        assert_eq!(d.table().vr("gain"), Some(2));
        assert_eq!(d.bindings(), &[B::In(0), B::In(1), B::Gain]);
    }

    #[test]
    fn a_clash_of_names_is_refused_and_leaves_the_declarations_as_they_were() {
        let mut d = Declared::new();
        d.add(B::Gain, Variable::real_input("y", 0, 0.0));
        assert!(d
            .declare(B::In(0), Variable::real_input("y", 0, 0.0))
            .is_err());
        assert_eq!(d.bindings(), &[B::Gain]);
        assert_eq!(d.table().len(), 1);
    }
}

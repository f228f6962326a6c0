//! The consistency rules importers enforce (fmpy's validator, the FMI compliance
//! checker), as methods of [`Description`], so a model that breaks one fails to build
//! instead of failing in an importer.

use std::collections::{BTreeMap, BTreeSet};

use crate::description::{BaseType, Causality, Description, Error, Initial, Unknown, Variability};

impl Description {
    /// Every rule below, the first refusal returned.
    pub fn check(&self) -> Result<(), Error> {
        self.check_value_references()?;
        self.check_units()?;
        self.check_declared_types()?;
        self.check_start_values()?;
        self.check_outputs()?;
        self.check_initial_unknowns()
    }

    /// No two variables of one access type (Real; Integer with Enumeration) share a
    /// value reference.
    pub fn check_value_references(&self) -> Result<(), Error> {
        let mut seen = BTreeMap::new();
        for v in &self.variables {
            if let Some(first) = seen.insert((v.base_type.access(), v.value_reference), &v.name) {
                return Err(Error(format!(
                    "duplicate value reference {} ({} and {first})",
                    v.value_reference, v.name
                )));
            }
        }
        Ok(())
    }

    /// Every variable's unit is declared in UnitDefinitions.
    pub fn check_units(&self) -> Result<(), Error> {
        for v in &self.variables {
            if let Some(u) = v.unit.as_ref().filter(|u| !self.units.contains(u)) {
                return Err(Error(format!("unit {u} of {} is not declared", v.name)));
            }
        }
        Ok(())
    }

    /// Every Enumeration variable names an Enumeration type with at least one item.
    pub fn check_declared_types(&self) -> Result<(), Error> {
        for v in self
            .variables
            .iter()
            .filter(|v| v.base_type == BaseType::Enumeration)
        {
            let t = v
                .declared_type
                .as_ref()
                .ok_or_else(|| Error(format!("Enumeration {} needs a declaredType", v.name)))?;
            let ty = self
                .simple_type(t)
                .filter(|ty| ty.base_type == BaseType::Enumeration)
                .ok_or_else(|| Error(format!("unknown enumeration type {t} of {}", v.name)))?;
            if ty.items.is_empty() {
                return Err(Error(format!(
                    "enumeration type {t} of {} has no items",
                    v.name
                )));
            }
        }
        Ok(())
    }

    /// Start values where the standard wants them and nowhere else: inputs and
    /// parameters have one, calculated variables (outputs by default) have none; inputs
    /// carry no `initial`; parameters are not constant.
    pub fn check_start_values(&self) -> Result<(), Error> {
        for v in &self.variables {
            let has_start = v.start.is_some();
            let refusal = match v.causality {
                Causality::Input if !has_start => Some(("input", "needs a start value")),
                Causality::Input if v.initial.is_some() => Some(("input", "must not have initial")),
                Causality::Parameter if !has_start => Some(("parameter", "needs a start value")),
                Causality::Parameter if v.variability == Variability::Constant => {
                    Some(("parameter", "is constant"))
                }
                _ if has_start && v.effective_initial() == Some(Initial::Calculated) => {
                    Some(("calculated", "must not have a start"))
                }
                _ => None,
            };
            if let Some((kind, rule)) = refusal {
                return Err(Error(format!("{kind} {} {rule}", v.name)));
            }
        }
        Ok(())
    }

    /// ModelStructure/Outputs lists each output once, and an output depends on inputs
    /// only.
    pub fn check_outputs(&self) -> Result<(), Error> {
        let unknowns = &self.model_structure.outputs;
        let expected = self.indices(|v| v.causality == Causality::Output);
        self.same_set("Outputs", unknowns, &expected)?;
        for u in unknowns {
            for &d in u.dependencies.iter().flatten() {
                let dep = self.by_index(d);
                if dep.causality != Causality::Input {
                    return Err(Error(format!(
                        "output {} depends on {}, which is not an input",
                        self.by_index(u.index).name,
                        dep.name
                    )));
                }
            }
        }
        Ok(())
    }

    /// ModelStructure/InitialUnknowns lists exactly the calculated parameters and the
    /// outputs whose initial value the FMU computes (`initial` approx or calculated).
    pub fn check_initial_unknowns(&self) -> Result<(), Error> {
        let expected = self.indices(|v| match v.causality {
            Causality::CalculatedParameter => true,
            Causality::Output => {
                matches!(
                    v.effective_initial(),
                    Some(Initial::Approx | Initial::Calculated)
                )
            }
            _ => false,
        });
        self.same_set(
            "InitialUnknowns",
            &self.model_structure.initial_unknowns,
            &expected,
        )
    }

    fn indices(&self, keep: impl Fn(&crate::Variable) -> bool) -> BTreeSet<usize> {
        self.variables
            .iter()
            .filter(|v| keep(v))
            .map(|v| v.index)
            .collect()
    }

    /// `unknowns` names each index of `expected` once and nothing else; the message
    /// names the first variable that is missing, extra or repeated.
    fn same_set(
        &self,
        section: &str,
        unknowns: &[Unknown],
        expected: &BTreeSet<usize>,
    ) -> Result<(), Error> {
        let mut listed = BTreeSet::new();
        for u in unknowns {
            let name = &self.by_index(u.index).name;
            if !expected.contains(&u.index) {
                return Err(Error(format!(
                    "ModelStructure/{section} must not list {name}"
                )));
            }
            if !listed.insert(u.index) {
                return Err(Error(format!(
                    "ModelStructure/{section} lists {name} twice"
                )));
            }
        }
        if let Some(&missing) = expected.difference(&listed).next() {
            return Err(Error(format!(
                "ModelStructure/{section} must list {}",
                self.by_index(missing).name
            )));
        }
        Ok(())
    }
}

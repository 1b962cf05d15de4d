//! The plants declare the names the master's default rule connects (see `names.rs` for the
//! controller's side), each made once by its binding.

use model_description::parse_element;
use modelfree_plant_fmu::description::{description, PlantVar};
use modelfree_plant_models::{PlantConfig, PlantKind};
use modelfree_simulate::master::{FED_BY_PLANT, FEEDS_PLANT, PLANT_Y_TRUE};

#[test]
fn the_plants_declare_the_default_rules_names() {
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let (_, vars) = description(&PlantConfig::new(kind)).unwrap();
        for (vr, b) in vars.bindings().iter().enumerate() {
            let var = vars
                .table()
                .by_name(&b.name(kind))
                .expect("declared by its name");
            assert_eq!(var.value_reference, vr as u32, "{kind:?} {}", var.name);
        }
        let base = |b: PlantVar| parse_element(&b.name(kind)).0.to_string();
        assert_eq!(
            FED_BY_PLANT.map(String::from),
            [base(PlantVar::Y(0)), base(PlantVar::UApplied(0))]
        );
        assert_eq!(FEEDS_PLANT.map(String::from), [base(PlantVar::U(0))]);
        assert_eq!(PLANT_Y_TRUE, base(PlantVar::YTrue(0)));
        assert_eq!(PlantVar::YTrue(1).name(kind), "y_true[2]");
    }
}

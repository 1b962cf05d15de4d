//! Writes the FMI 3.0 modelDescription.xml of both default plants, for the schema and fmpy
//! checks of tests/fmi/test_fmi3_description.py.
//!
//! `cargo run -p modelfree-plants --example plant_fmi3_description -- OUT_DIR` writes
//! OUT_DIR/linear2x2.fmi3.xml and OUT_DIR/three_tanks.fmi3.xml, and beside each the 2.0 rendering
//! of the same table (`.fmi2.xml`, what the plant FMU holds).

use std::path::PathBuf;
use std::process::ExitCode;

use model_description::write_model_description_with_guid;
use modelfree_plant_fmu::description::{description, model_description_xml_fmi3, model_identifier};
use modelfree_plant_models::{PlantConfig, PlantKind};

fn main() -> ExitCode {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [out] = &args[..] else {
        eprintln!("usage: plant_fmi3_description OUT_DIR");
        return ExitCode::from(2);
    };
    for kind in [PlantKind::Linear2x2, PlantKind::ThreeTanks] {
        let config = PlantConfig::new(kind);
        let id = model_identifier(&config).expect("a default plant has its kind's identifier");
        let path = out.join(id).with_extension("fmi3.xml");
        let fmi2 = description(&config)
            .map(|(info, vars)| write_model_description_with_guid(&info, vars.table()).0);
        let written = model_description_xml_fmi3(&config).and_then(|xml| {
            std::fs::write(&path, xml).map_err(|e| e.to_string())?;
            std::fs::write(path.with_extension("").with_extension("fmi2.xml"), fmi2?)
                .map_err(|e| e.to_string())
        });
        match written {
            Ok(()) => println!("{}", path.display()),
            Err(e) => {
                eprintln!("error: {}: {e}", path.display());
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::SUCCESS
}

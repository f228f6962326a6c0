//! The variable table of TractionControl, generated from `modelDescription.xml.in` (see the
//! `fmi-codegen` crate).
fn main() {
    fmi_codegen::build("modelDescription.xml.in");
}

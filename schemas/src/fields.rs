//! Helpers to declare Arrow fields with their physical units.

use std::collections::HashMap;
use std::sync::Arc;

use arrow::datatypes::{DataType, Field, FieldRef, Fields};

/// Field metadata key holding a column's unit (e.g. `mm`, `pF`, `ns`).
pub const UNIT_KEY: &str = "unit";

/// A field of `data_type`, with `unit` in its metadata unless empty.
pub fn field(name: &str, data_type: DataType, nullable: bool, unit: &str) -> FieldRef {
    let mut f = Field::new(name, data_type, nullable);
    if !unit.is_empty() {
        f = f.with_metadata(HashMap::from([(UNIT_KEY.to_string(), unit.to_string())]));
    }
    Arc::new(f)
}

/// A non-nullable list of `item` values (the list's unit is the items' unit).
pub fn list_of(name: &str, item: DataType, unit: &str) -> FieldRef {
    let item = Arc::new(Field::new("element", item, false));
    field(name, DataType::List(item), false, unit)
}

/// A non-nullable list of structs with the given fields.
pub fn struct_of(name: &str, fields: Vec<FieldRef>) -> FieldRef {
    let item = Arc::new(Field::new("element", DataType::Struct(Fields::from(fields)), false));
    field(name, DataType::List(item), false, "")
}

/// A non-nullable list of 3-vectors of `f32` (`[x, y, z]`), with `unit`.
pub fn vec3_field(name: &str, unit: &str) -> FieldRef {
    let xyz = Arc::new(Field::new("element", DataType::Float32, false));
    let item = Arc::new(Field::new("element", DataType::FixedSizeList(xyz, 3), false));
    field(name, DataType::List(item), false, unit)
}

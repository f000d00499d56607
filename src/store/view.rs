//! One typed view of a stored table's batch, built from the table's declared schema
//! ([`super::schema`]), as arrow-rs reads with `AsArray`: a reader names a column and
//! gets the Arrow array of the type the schema declares for it, or a message naming the
//! table, the column and the type. Asking for a column the schema does not declare, or
//! for another type than declared, is a bug of ours and panics in every build, so a
//! reader cannot drift from the writer; a file that lacks a declared column is an input
//! error and comes back as the message.

use super::schema::{self, Kind, TableSchema};
use arrow_array::cast::AsArray;
use arrow_array::types::{Float64Type, UInt32Type, UInt64Type};
use arrow_array::{ArrayRef, BooleanArray, Float64Array, ListArray, RecordBatch, StringArray, UInt32Array, UInt64Array};

/// A batch of one declared table.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    schema: &'static TableSchema,
    batch: &'a RecordBatch,
}

impl<'a> View<'a> {
    /// A batch of the declared table `table` (`runs`, `poincare`, …, `bifurcations`).
    pub fn new(table: &str, batch: &'a RecordBatch) -> View<'a> {
        let schema = schema::table(table)
            .or_else(|| (table == schema::bifurcations().name).then(schema::bifurcations))
            .unwrap_or_else(|| panic!("{table} is not a declared table"));
        View { schema, batch }
    }

    /// A batch of the runs table.
    pub fn runs(batch: &'a RecordBatch) -> View<'a> {
        View::new("runs", batch)
    }

    /// Its rows.
    pub fn rows(&self) -> usize {
        self.batch.num_rows()
    }

    fn array(&self, name: &str, kind: Kind) -> &'a ArrayRef {
        let t = self.schema.name;
        let declared = self.schema.column(name).unwrap_or_else(|| panic!("{t}.{name} is not a declared column"));
        assert_eq!(declared.kind, kind, "{t}.{name} is declared {}, read as {}", declared.kind.as_str(), kind.as_str());
        static NONE: std::sync::LazyLock<ArrayRef> =
            std::sync::LazyLock::new(|| std::sync::Arc::new(arrow_array::NullArray::new(0)));
        self.batch.column_by_name(name).unwrap_or(&NONE)
    }

    fn missing(&self, name: &str, kind: Kind) -> String {
        format!("{} table: no {} column {name}", self.schema.name, kind.as_str())
    }

    /// A declared f64 column, or `None` when the file lacks it.
    pub fn f64_opt(&self, name: &str) -> Option<&'a Float64Array> {
        self.array(name, Kind::F64).as_primitive_opt::<Float64Type>()
    }
    /// A declared f64 column.
    pub fn f64(&self, name: &str) -> Result<&'a Float64Array, String> {
        self.f64_opt(name).ok_or_else(|| self.missing(name, Kind::F64))
    }
    /// A declared u32 column, or `None` when the file lacks it.
    pub fn u32_opt(&self, name: &str) -> Option<&'a UInt32Array> {
        self.array(name, Kind::U32).as_primitive_opt::<UInt32Type>()
    }
    /// A declared u32 column.
    pub fn u32(&self, name: &str) -> Result<&'a UInt32Array, String> {
        self.u32_opt(name).ok_or_else(|| self.missing(name, Kind::U32))
    }
    /// A declared u64 column, or `None` when the file lacks it.
    pub fn u64_opt(&self, name: &str) -> Option<&'a UInt64Array> {
        self.array(name, Kind::U64).as_primitive_opt::<UInt64Type>()
    }
    /// A declared u64 column.
    pub fn u64(&self, name: &str) -> Result<&'a UInt64Array, String> {
        self.u64_opt(name).ok_or_else(|| self.missing(name, Kind::U64))
    }
    /// A declared string column, or `None` when the file lacks it.
    pub fn str_opt(&self, name: &str) -> Option<&'a StringArray> {
        self.array(name, Kind::Str).as_string_opt::<i32>()
    }
    /// A declared string column.
    pub fn str(&self, name: &str) -> Result<&'a StringArray, String> {
        self.str_opt(name).ok_or_else(|| self.missing(name, Kind::Str))
    }
    /// A declared bool column, or `None` when the file lacks it.
    pub fn bool_opt(&self, name: &str) -> Option<&'a BooleanArray> {
        self.array(name, Kind::Bool).as_boolean_opt()
    }
    /// A declared list<f64> column, or `None` when the file lacks it.
    pub fn list_opt(&self, name: &str) -> Option<&'a ListArray> {
        self.array(name, Kind::ListF64).as_list_opt::<i32>()
    }
    /// A declared list<f64> column.
    pub fn list(&self, name: &str) -> Result<&'a ListArray, String> {
        self.list_opt(name).ok_or_else(|| self.missing(name, Kind::ListF64))
    }
    /// Row `i` of a list<f64> column as a slice of its values (`None` where null).
    pub fn list_values(list: &'a ListArray, i: usize) -> Option<Vec<f64>> {
        use arrow_array::Array;
        list.is_valid(i).then(|| list.value(i).as_primitive::<Float64Type>().values().to_vec())
    }
    /// The kind the schema declares for `name` (a column named by the user, say), if any.
    pub fn kind_of(&self, name: &str) -> Option<Kind> {
        self.schema.column(name).map(|c| c.kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn a_declared_column_comes_back_typed_and_a_missing_one_is_named() {
        let schema =
            Arc::new(arrow_schema::Schema::new(vec![arrow_schema::Field::new("rms_xh", arrow_schema::DataType::Float64, true)]));
        let b = RecordBatch::try_new(schema, vec![Arc::new(Float64Array::from(vec![1.5]))]).unwrap();
        let v = View::runs(&b);
        assert_eq!(v.f64("rms_xh").unwrap().value(0), 1.5);
        assert_eq!(v.str("status").unwrap_err(), "runs table: no string column status");
        assert!(v.u32_opt("motion_n").is_none());
    }

    #[test]
    #[should_panic(expected = "runs.rms_xh is declared f64, read as string")]
    fn reading_a_column_as_another_type_than_declared_is_a_bug() {
        let schema =
            Arc::new(arrow_schema::Schema::new(vec![arrow_schema::Field::new("rms_xh", arrow_schema::DataType::Float64, true)]));
        let b = RecordBatch::try_new(schema, vec![Arc::new(Float64Array::from(vec![1.5]))]).unwrap();
        let _ = View::runs(&b).str_opt("rms_xh");
    }

    #[test]
    #[should_panic(expected = "runs.rms_x is not a declared column")]
    fn reading_an_undeclared_column_is_a_bug() {
        let schema =
            Arc::new(arrow_schema::Schema::new(vec![arrow_schema::Field::new("rms_xh", arrow_schema::DataType::Float64, true)]));
        let b = RecordBatch::try_new(schema, vec![Arc::new(Float64Array::from(vec![1.5]))]).unwrap();
        let _ = View::runs(&b).f64_opt("rms_x");
    }
}

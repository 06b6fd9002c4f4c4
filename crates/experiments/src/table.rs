//! CSV output through the `csv` crate: a field is quoted when it needs it (a comma, a quote
//! or a line break — in an action name, say), lines end in `\n`, every row has the header's
//! number of fields. pandas (`read_csv`) and NumPy (`genfromtxt`) read the result directly.

/// A CSV table built in memory.
///
/// # Examples
///
/// ```
/// use rtqmdp_experiments::table::CsvText;
/// let mut t = CsvText::new(&["action", "q"]);
/// t.row(["F100", "-12.5"]);
/// t.row(["turn, then walk", "-3"]);
/// assert_eq!(t.finish(), "action,q\nF100,-12.5\n\"turn, then walk\",-3\n");
/// ```
pub struct CsvText {
    writer: csv::Writer<Vec<u8>>,
    fields: usize,
}

impl CsvText {
    /// A table with the column names `header`.
    pub fn new(header: &[&str]) -> Self {
        let mut t = Self {
            writer: csv::WriterBuilder::new()
                .terminator(csv::Terminator::Any(b'\n'))
                .from_writer(Vec::new()),
            fields: header.len(),
        };
        t.row(header.iter().copied());
        t
    }

    /// Appends a row of fields (already formatted).
    ///
    /// # Panics
    /// When the row has another number of fields than the header (a programming error).
    pub fn row<I, F>(&mut self, fields: I)
    where
        I: IntoIterator<Item = F>,
        F: AsRef<[u8]>,
    {
        let record: csv::ByteRecord = fields.into_iter().collect();
        assert_eq!(
            record.len(),
            self.fields,
            "a CSV row has the header's number of fields"
        );
        self.writer
            .write_byte_record(&record)
            .expect("writing a CSV record to memory cannot fail");
    }

    /// The table as text.
    pub fn finish(self) -> String {
        let bytes = self
            .writer
            .into_inner()
            .expect("flushing a CSV writer into memory cannot fail");
        String::from_utf8_lossy(&bytes).into_owned()
    }
}

/// A number with two decimals, or an empty field when it is not finite (a mean that does not
/// exist, a value not defined for the row).
pub fn two_decimals_or_empty(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2}")
    } else {
        String::new()
    }
}

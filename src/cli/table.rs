//! The text tables every command prints: columns with a header, a minimum width, an alignment
//! and the gap before them; rows are formatted (or printed) one at a time, so a command can
//! print each row as soon as its numbers exist.
//!
//! A cell wider than its column widens only its own row, as `format!("{:>10}")` does; a column
//! of width 0 takes its cells as they are (the last, free-text column of a table).
//!
//! `csv_text`: the same commands' CSV files.

use std::fmt::Write as _;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Right,
}

/// One column: header text, alignment, minimum width, and the spaces before it (1 by default;
/// the table's indent stands before the first column).
#[derive(Debug, Clone)]
pub struct Column {
    pub header: String,
    pub align: Align,
    pub width: usize,
    pub gap: usize,
}

impl Column {
    pub fn left(header: impl Into<String>, width: usize) -> Column {
        Column { header: header.into(), align: Align::Left, width, gap: 1 }
    }

    pub fn right(header: impl Into<String>, width: usize) -> Column {
        Column { header: header.into(), align: Align::Right, width, gap: 1 }
    }

    /// Sets the spaces before this column.
    pub fn gap(mut self, gap: usize) -> Column {
        self.gap = gap;
        self
    }
}

#[derive(Debug, Clone)]
pub struct Table {
    indent: usize,
    columns: Vec<Column>,
}

impl Table {
    /// A table whose lines start with `indent` spaces.
    pub fn new(indent: usize, columns: Vec<Column>) -> Table {
        Table { indent, columns }
    }

    /// The header line: every column's header in its place.
    pub fn header(&self) -> String {
        let headers: Vec<&str> = self.columns.iter().map(|c| c.header.as_str()).collect();
        self.line(&headers)
    }

    /// One row, cell `i` in column `i`. A row with fewer cells leaves the last columns out;
    /// with more cells, the extra ones follow after one space each.
    pub fn line<S: AsRef<str>>(&self, cells: &[S]) -> String {
        let mut out = " ".repeat(self.indent);
        for (i, cell) in cells.iter().enumerate() {
            let cell = cell.as_ref();
            let Some(c) = self.columns.get(i) else {
                let _ = write!(out, " {cell}");
                continue;
            };
            if i > 0 {
                out.extend(std::iter::repeat_n(' ', c.gap));
            }
            let _ = match c.align {
                Align::Left => write!(out, "{cell:<w$}", w = c.width),
                Align::Right => write!(out, "{cell:>w$}", w = c.width),
            };
        }
        out
    }

    /// The header and every row, each line ending in a newline; no header line when every
    /// header is empty (a key-value list).
    pub fn render<S: AsRef<str>>(&self, rows: &[Vec<S>]) -> String {
        let mut out = String::new();
        if self.columns.iter().any(|c| !c.header.is_empty()) {
            out += &self.header();
            out.push('\n');
        }
        for r in rows {
            out += &self.line(r);
            out.push('\n');
        }
        out
    }

    pub fn print_header(&self) {
        println!("{}", self.header());
    }

    pub fn print_row<S: AsRef<str>>(&self, cells: &[S]) {
        println!("{}", self.line(cells));
    }

    pub fn print<S: AsRef<str>>(&self, rows: &[Vec<S>]) {
        print!("{}", self.render(rows));
    }
}

/// A CSV file's text: `header`, then one line per row, each `\n`-terminated. Quoting is the csv
/// crate's (RFC 4180): a field is quoted only where it holds a comma, a quote or a line break,
/// and a quote inside is doubled, so a device or label is written as it is.
pub fn csv_text<R, F>(header: &[&str], rows: R) -> String
where
    R: IntoIterator<Item = Vec<F>>,
    F: AsRef<[u8]>,
{
    // `flexible`: the writer never refuses a record, so writing into memory cannot fail.
    let mut w = csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).flexible(true).from_writer(Vec::new());
    let _ = w.write_record(header);
    for row in rows {
        let _ = w.write_record(&row);
    }
    let bytes = w.into_inner().map_err(|e| e.into_inner().get_ref().clone()).unwrap_or_else(|bytes| bytes);
    String::from_utf8_lossy(&bytes).into_owned()
}

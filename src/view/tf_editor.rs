//! The transfer-function editor's logic: control points `[s, r, g, b, a]` edited by pointer
//! gestures in the editor's normalised frame (x = s, y = opacity, both 0..1, y up). The window's
//! egui widget (ui.rs) and `--script` feed it the same `TfInput`s.
//!
//! Rules: a press within the pick radius of a point selects it and starts dragging it; a press
//! elsewhere adds a point there (colour: the TF's colour at that s, so the curve keeps its
//! colour) and drags it. A dragged point keeps its place in the order: its s stays between its
//! neighbours'. Delete removes the selected point (never the last one).

use crate::transfer::TransferFunction;

/// Pick radius in the editor's normalised units when a caller gives none (`--script`): 3% of
/// the editor's width and height, about 8 pixels of the window's editor.
pub const DEFAULT_PICK: [f64; 2] = [0.03, 0.03];

/// One pointer gesture or edit in the editor's normalised frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TfInput {
    /// Primary button down at `(s, a)`.
    Press { s: f64, a: f64 },
    /// Pointer moved to `(s, a)` with the button held.
    Move { s: f64, a: f64 },
    /// Button released.
    Release,
    /// Secondary click at `(s, a)`: deletes the point there.
    DeleteAt { s: f64, a: f64 },
    /// Delete the selected point.
    DeleteSelected,
    /// Colour of the selected point.
    Color([f64; 3]),
    /// Select a point by index (the side panel's list).
    Select(usize),
}

#[derive(Debug, Clone, PartialEq)]
pub struct TfEditor {
    points: Vec<[f64; 5]>,
    pub selected: Option<usize>,
    dragging: bool,
}

impl TfEditor {
    pub fn new(tf: &TransferFunction) -> TfEditor {
        TfEditor { points: tf.points().to_vec(), selected: None, dragging: false }
    }

    pub fn points(&self) -> &[[f64; 5]] {
        &self.points
    }

    /// Whether a point is being dragged (the viewer previews at reduced resolution meanwhile).
    pub fn dragging(&self) -> bool {
        self.dragging
    }

    /// The point within `pick` (normalised radii along s and a) of `(s, a)`, the nearest first.
    pub fn hit(&self, s: f64, a: f64, pick: [f64; 2]) -> Option<usize> {
        let d = |p: &[f64; 5]| ((p[0] - s) / pick[0]).powi(2) + ((p[4] - a) / pick[1]).powi(2);
        self.points.iter().enumerate().filter(|(_, p)| d(p) <= 1.0).min_by(|(_, p), (_, q)| d(p).total_cmp(&d(q))).map(|(i, _)| i)
    }

    /// Applies one gesture; returns whether the points changed.
    pub fn handle(&mut self, input: TfInput, pick: [f64; 2]) -> bool {
        let unit = |v: f64| if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
        match input {
            TfInput::Press { s, a } => {
                let (s, a) = (unit(s), unit(a));
                if let Some(i) = self.hit(s, a, pick) {
                    self.selected = Some(i);
                    self.dragging = true;
                    return false;
                }
                let tf = TransferFunction::new(self.points.clone()).expect("the editor's points stay valid");
                let c = tf.eval(s);
                // After the last point with s' <= s, so a point added at an existing s lands
                // after it, as TransferFunction's sort would put it.
                let i = self.points.partition_point(|p| p[0] <= s);
                self.points.insert(i, [s, c[0], c[1], c[2], a]);
                self.selected = Some(i);
                self.dragging = true;
                true
            }
            TfInput::Move { s, a } => {
                let Some(i) = self.selected.filter(|_| self.dragging) else { return false };
                let lo = if i > 0 { self.points[i - 1][0] } else { 0.0 };
                let hi = if i + 1 < self.points.len() { self.points[i + 1][0] } else { 1.0 };
                let p = &mut self.points[i];
                let new = [unit(s).clamp(lo, hi), unit(a)];
                let changed = p[0] != new[0] || p[4] != new[1];
                (p[0], p[4]) = (new[0], new[1]);
                changed
            }
            TfInput::Release => {
                self.dragging = false;
                false
            }
            TfInput::DeleteAt { s, a } => match self.hit(unit(s), unit(a), pick) {
                Some(i) => self.delete(i),
                None => false,
            },
            TfInput::DeleteSelected => match self.selected {
                Some(i) => self.delete(i),
                None => false,
            },
            TfInput::Color(rgb) => {
                let Some(i) = self.selected else { return false };
                let p = &mut self.points[i];
                let new = rgb.map(unit);
                let changed = p[1..4] != new;
                p[1..4].copy_from_slice(&new);
                changed
            }
            TfInput::Select(i) => {
                self.selected = (i < self.points.len()).then_some(i);
                false
            }
        }
    }

    fn delete(&mut self, i: usize) -> bool {
        self.dragging = false;
        if self.points.len() <= 1 {
            return false;
        }
        self.points.remove(i);
        self.selected = None;
        true
    }

    /// The edited TF with `table_size` entries (the scene's `[render] tf_table`).
    pub fn transfer(&self, table_size: usize) -> crate::Result<TransferFunction> {
        TransferFunction::new(self.points.clone())?.with_table_size(table_size)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn editor() -> TfEditor {
        TfEditor::new(&TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.5, 0.0, 1.0]]).unwrap())
    }

    #[test]
    fn press_on_empty_space_adds_a_point_with_the_curves_colour() {
        let mut e = editor();
        assert!(e.handle(TfInput::Press { s: 0.5, a: 0.2 }, DEFAULT_PICK));
        assert_eq!(e.points().len(), 3);
        assert_eq!(e.points()[1], [0.5, 0.5, 0.25, 0.0, 0.2]);
        assert_eq!(e.selected, Some(1));
    }

    #[test]
    fn a_dragged_point_stays_between_its_neighbours() {
        let mut e = editor();
        e.handle(TfInput::Press { s: 0.5, a: 0.2 }, DEFAULT_PICK);
        e.handle(TfInput::Release, DEFAULT_PICK);
        e.handle(TfInput::Press { s: 0.51, a: 0.21 }, DEFAULT_PICK);
        assert_eq!(e.points().len(), 3, "a press on a point picks it");
        assert!(e.handle(TfInput::Move { s: 1.7, a: 0.9 }, DEFAULT_PICK));
        assert_eq!(e.points()[1][0], 1.0);
        assert_eq!(e.points()[1][4], 0.9);
        e.handle(TfInput::Release, DEFAULT_PICK);
        assert!(!e.handle(TfInput::Move { s: 0.3, a: 0.3 }, DEFAULT_PICK), "no drag after release");
    }

    #[test]
    fn delete_keeps_at_least_one_point() {
        let mut e = editor();
        assert!(e.handle(TfInput::DeleteAt { s: 0.0, a: 0.0 }, DEFAULT_PICK));
        assert!(!e.handle(TfInput::DeleteAt { s: 1.0, a: 1.0 }, DEFAULT_PICK));
        assert_eq!(e.points().len(), 1);
    }
}

//! Command-line values that are more than a string: the `--size WxH` override, `--tile
//! WxH[-ORDER]`, and the enum options, parsed by clap with errors that name the value and list
//! the allowed ones (which `--help` lists too, from the same `ValueEnum`).

use crate::scene::{Scene, Tile};
use clap::builder::{PossibleValue, TypedValueParser};
use clap::error::ErrorKind;
use clap::ValueEnum;
use std::ffi::OsStr;
use std::marker::PhantomData;

/// `--size WxH` (or `WxH` with a capital X): the image size that replaces a scene's, the one
/// type every command with `--size` takes. Both sides are at least 1; the scene's own limits are
/// checked where the scene is validated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Size {
    pub width: u32,
    pub height: u32,
}

impl Size {
    /// Gives `sc` this image size.
    pub fn apply(self, sc: &mut Scene) {
        sc.width = self.width;
        sc.height = self.height;
    }
}

impl std::str::FromStr for Size {
    type Err = String;
    fn from_str(s: &str) -> Result<Size, String> {
        let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 512x512"))?;
        let width: u32 = w.trim().parse().map_err(|_| format!("{s:?}: bad width"))?;
        let height: u32 = h.trim().parse().map_err(|_| format!("{s:?}: bad height"))?;
        if width == 0 || height == 0 {
            return Err(format!("{s:?}: width and height must be > 0"));
        }
        Ok(Size { width, height })
    }
}

impl std::fmt::Display for Size {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{}", self.width, self.height)
    }
}

/// `--tile 16x8` or `--tile 32x4-morton`: a workgroup shape (powers of two, at most 1024
/// invocations) and pixel order.
pub fn parse_tile(s: &str) -> Result<Tile, String> {
    Tile::parse_arg(s)
}

/// The names a `ValueEnum` accepts, in declaration order.
pub fn names<E: ValueEnum>() -> Vec<String> {
    E::value_variants().iter().filter_map(E::to_possible_value).map(|v| v.get_name().to_string()).collect()
}

/// clap's parser of a `ValueEnum`, with the error `unknown WHAT "VALUE" (--FLAG): use a, b, c`.
#[derive(Clone)]
pub struct EnumArg<E> {
    what: &'static str,
    enum_type: PhantomData<E>,
}

/// The parser for an enum option whose values are `what`s (e.g. "skip mode").
pub fn enum_arg<E>(what: &'static str) -> EnumArg<E> {
    EnumArg { what, enum_type: PhantomData }
}

impl<E: ValueEnum + Clone + Send + Sync + 'static> TypedValueParser for EnumArg<E> {
    type Value = E;

    fn parse_ref(&self, cmd: &clap::Command, arg: Option<&clap::Arg>, value: &OsStr) -> Result<E, clap::Error> {
        let s = value.to_string_lossy();
        <E as ValueEnum>::from_str(&s, false).map_err(|_| {
            let flag = arg.and_then(clap::Arg::get_long).map(|l| format!(" (--{l})")).unwrap_or_default();
            let allowed = names::<E>().join(", ");
            let msg = format!("unknown {} {s:?}{flag}: use {allowed}\n\nFor more information, try '--help'.\n", self.what);
            clap::Error::raw(ErrorKind::InvalidValue, msg).with_cmd(cmd)
        })
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(E::value_variants().iter().filter_map(E::to_possible_value)))
    }
}

// `bench::Path` is the pipeline `bench --paths` picks; its names are `Path::name`'s.
impl ValueEnum for crate::bench::Path {
    fn value_variants<'a>() -> &'a [Self] {
        &[crate::bench::Path::Compute, crate::bench::Path::Fragment]
    }

    fn to_possible_value(&self) -> Option<PossibleValue> {
        let help = match self {
            crate::bench::Path::Compute => "wgpu's compute ray caster",
            crate::bench::Path::Fragment => "the same ray caster in fragment shaders (raster pipeline)",
        };
        Some(PossibleValue::new(self.name()).help(help))
    }
}

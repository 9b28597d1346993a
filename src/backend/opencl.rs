//! OpenCL backend (next issue).
use crate::error::{Error,Result}; use super::{Backend,Frame}; use crate::scene::Scene;
pub struct OpenClBackend;
impl OpenClBackend { pub fn new(_d: Option<&str>) -> Result<Self> { Err(Error::Device("OpenCL backend not built yet".into())) } }
impl Backend for OpenClBackend { fn name(&self)->&'static str {"opencl"} fn device_name(&self)->String{String::new()} fn render(&mut self,_s:&Scene)->Result<Frame>{unreachable!()} }

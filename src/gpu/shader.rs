//! WGSL kernels: `#import` preprocessing, naga validation, override constants (with the code they
//! rule out removed, prune.rs), SPIR-V and reflection of what the pipeline needs (bindings,
//! immediate-data size, workgroup size).
//!
//! A kernel is one file in shaders/ with an entry point `main`; shared code lives in
//! shaders/shared/ and is brought in with a line `#import name` (each file once).

use super::error::{GpuError, GpuResult};
use naga::valid::{Capabilities, ValidationFlags, Validator};
use std::collections::HashSet;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/shaders.rs"));
}

/// Names of all WGSL files (relative to shaders/, without extension), kernels and shared.
pub fn all_files() -> impl Iterator<Item = &'static str> {
    embedded::FILES.iter().map(|(name, _)| *name)
}

/// Names of the kernels: the files outside shaders/shared/.
pub fn kernel_names() -> impl Iterator<Item = &'static str> {
    all_files().filter(|n| !n.starts_with("shared/"))
}

fn embedded_source(name: &str) -> Option<String> {
    embedded::FILES.iter().find(|(n, _)| *n == name).map(|(_, s)| s.to_string())
}

/// Where sources come from: a file name (relative to shaders/, no extension) to its text.
pub type Sources<'a> = &'a dyn Fn(&str) -> Option<String>;

/// A kernel's source with its imports expanded, and where each line came from.
pub struct Preprocessed {
    pub text: String,
    /// For each line of `text`: (file name, 1-based line in that file).
    origin: Vec<(String, u32)>,
}

impl Preprocessed {
    /// The files this source was expanded from (the kernel and every shared file it imports).
    pub fn files(&self) -> HashSet<&str> {
        self.origin.iter().map(|(f, _)| f.as_str()).collect()
    }

    /// "shaders/FILE.wgsl:LINE:COL" for a span of the expanded text.
    fn locate(&self, span: naga::Span) -> String {
        if !span.is_defined() {
            return "shaders/(unknown)".into();
        }
        let loc = span.location(&self.text);
        match self.origin.get(loc.line_number as usize - 1) {
            Some((file, line)) => format!("shaders/{file}.wgsl:{line}:{}", loc.line_position),
            None => "shaders/(end of input)".into(),
        }
    }
}

fn preprocess(name: &str, sources: Sources) -> GpuResult<Preprocessed> {
    let mut out = Preprocessed { text: String::new(), origin: Vec::new() };
    let mut seen = HashSet::new();
    expand(name, sources, &mut out, &mut seen)?;
    Ok(out)
}

fn expand(name: &str, sources: Sources, out: &mut Preprocessed, seen: &mut HashSet<String>) -> GpuResult<()> {
    let text = sources(name).ok_or_else(|| GpuError::ShaderNotFound(name.to_string()))?;
    if !seen.insert(name.to_string()) {
        return Ok(());
    }
    for (i, line) in text.lines().enumerate() {
        if let Some(import) = line.trim().strip_prefix("#import") {
            let target = format!("shared/{}", import.trim());
            if sources(&target).is_none() {
                return Err(GpuError::Shader(format!(
                    "shaders/{name}.wgsl:{}: imports unknown shared file '{}'",
                    i + 1,
                    import.trim()
                )));
            }
            expand(&target, sources, out, seen)?;
        } else {
            out.text.push_str(line);
            out.text.push('\n');
            out.origin.push((name.to_string(), i as u32 + 1));
        }
    }
    Ok(())
}

/// The names of the override constants some file of shaders/ declares (`override NAME`).
pub fn declared_overrides() -> &'static HashSet<&'static str> {
    static NAMES: std::sync::OnceLock<HashSet<&'static str>> = std::sync::OnceLock::new();
    NAMES.get_or_init(|| {
        embedded::FILES
            .iter()
            .flat_map(|(_, source)| source.lines())
            .filter_map(|line| line.trim_start().strip_prefix("override "))
            .filter_map(|rest| rest.split(|c: char| c == ':' || c == '=' || c.is_whitespace()).next())
            .collect()
    })
}

/// The binding of a kernel's per-dispatch parameters: a read-only storage block that each
/// dispatch fills in the command stream (`Recorder::dispatch`). Kernels use neither push
/// constants nor uniform buffers: Mesa 22's lavapipe inlines their values into a freshly
/// compiled copy of a large kernel at every dispatch and never frees it (about 0.9 MB per
/// dispatch of the path tracer: memory grew without bound over a long render).
pub const DISPATCH_PARAMS_BINDING: u32 = 31;

/// The kind of resource a binding is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    StorageRead,
    StorageReadWrite,
    /// A storage image: the viewer's display image (`gpu::StorageImage`, written) or data
    /// (`gpu::DataImage`, read, or read and written).
    StorageImage,
    /// The per-dispatch parameters at `DISPATCH_PARAMS_BINDING`.
    DispatchParams,
}

/// One buffer binding a kernel's entry point uses, reflected from the WGSL.
#[derive(Clone, Debug)]
pub struct BindingInfo {
    pub name: String,
    pub group: u32,
    pub binding: u32,
    pub kind: BindingKind,
}

pub struct CompiledKernel {
    pub spirv: Vec<u32>,
    pub bindings: Vec<BindingInfo>,
    /// Size in bytes of the per-dispatch parameters (`DISPATCH_PARAMS_BINDING`), 0 if none.
    pub params_size: u32,
    pub workgroup_size: [u32; 3],
}

/// Parses and validates a file of shaders/ with its imports (no override values applied).
pub fn parse_and_validate(name: &str) -> GpuResult<(Preprocessed, naga::Module, naga::valid::ModuleInfo)> {
    parse_and_validate_from(name, &embedded_source)
}

/// As `parse_and_validate`, with the sources looked up in `sources`.
pub fn parse_and_validate_from(
    name: &str,
    sources: Sources,
) -> GpuResult<(Preprocessed, naga::Module, naga::valid::ModuleInfo)> {
    let pre = preprocess(name, sources)?;
    let module = naga::front::wgsl::parse_str(&pre.text).map_err(|e| {
        let mut msg = String::new();
        let mut labels = e.labels().peekable();
        let at = labels.peek().map(|(span, _)| pre.locate(*span)).unwrap_or_else(|| format!("shaders/{name}.wgsl"));
        msg += &format!("{at}: error: {}", e.message());
        for (span, label) in labels {
            msg += &format!("\n  {}: {label}", pre.locate(span));
        }
        GpuError::Shader(msg)
    })?;
    let info = validator().validate(&module).map_err(|e| GpuError::Shader(validation_message(&pre, name, &e)))?;
    Ok((pre, module, info))
}

fn validator() -> Validator {
    Validator::new(ValidationFlags::all(), Capabilities::IMMEDIATES)
}

fn validation_message<E: std::error::Error>(pre: &Preprocessed, name: &str, e: &naga::WithSpan<E>) -> String {
    let at = e.spans().next().map(|(span, _)| pre.locate(*span)).unwrap_or_else(|| format!("shaders/{name}.wgsl"));
    let mut msg = format!("{at}: validation error: {}", e.as_inner());
    let mut source = std::error::Error::source(e.as_inner());
    while let Some(s) = source {
        msg += &format!(": {s}");
        source = s.source();
    }
    for (span, label) in e.spans().skip(1) {
        msg += &format!("\n  {}: {label}", pre.locate(*span));
    }
    msg
}

/// Compiles kernel `name` to SPIR-V with the given `override` constant values.
pub fn compile(name: &str, constants: &[(&str, f64)]) -> GpuResult<CompiledKernel> {
    let (pre, module, info) = parse_and_validate(name)?;
    // Constants the kernel does not declare are ignored (callers pass one feature set to all),
    // but a name no WGSL file declares is a mistake: misspelt, it would leave the default.
    if let Some((unknown, _)) = constants.iter().find(|(k, _)| !declared_overrides().contains(k)) {
        return Err(GpuError::Shader(format!(
            "shaders/{name}.wgsl: override constant '{unknown}' is declared by no file of shaders/ (misspelt?)"
        )));
    }
    let declared: HashSet<&str> = module.overrides.iter().filter_map(|(_, o)| o.name.as_deref()).collect();
    let mut values = naga::back::PipelineConstants::default();
    for (k, v) in constants.iter().filter(|(k, _)| declared.contains(k)) {
        values.insert(k.to_string(), *v);
    }
    let (module, _) = naga::back::pipeline_constants::process_overrides(
        &module,
        &info,
        Some((naga::ShaderStage::Compute, "main")),
        &values,
    )
    .map_err(|e| GpuError::Shader(format!("shaders/{name}.wgsl: override constants: {e}")))?;
    let mut module = module.into_owned();
    super::prune::prune_constant_branches(&mut module);
    let info = validator().validate(&module).map_err(|e| GpuError::Shader(validation_message(&pre, name, &e)))?;
    let (ep_index, ep) = module
        .entry_points
        .iter()
        .enumerate()
        .find(|(_, ep)| ep.name == "main" && ep.stage == naga::ShaderStage::Compute)
        .ok_or_else(|| GpuError::Shader(format!("shaders/{name}.wgsl: no compute entry point 'main'")))?;
    let ep_info = info.get_entry_point(ep_index);

    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).map_err(|e| GpuError::Shader(format!("shaders/{name}.wgsl: layout: {e}")))?;
    let mut bindings = Vec::new();
    let mut params_size = 0;
    for (handle, var) in module.global_variables.iter() {
        if ep_info[handle].is_empty() {
            continue; // declared in a shared file, unused by this kernel
        }
        let var_name = var.name.clone().unwrap_or_default();
        let params = var.binding.as_ref().is_some_and(|b| b.binding == DISPATCH_PARAMS_BINDING);
        let kind = match var.space {
            naga::AddressSpace::Uniform | naga::AddressSpace::Immediate => {
                return Err(GpuError::Shader(format!(
                    "shaders/{name}.wgsl: '{var_name}': use var<storage, read> (uniform and immediate data leak memory on lavapipe; see DISPATCH_PARAMS_BINDING)"
                )))
            }
            naga::AddressSpace::Storage { access } if params => {
                if access.contains(naga::StorageAccess::STORE) {
                    return Err(GpuError::Shader(format!(
                        "shaders/{name}.wgsl: '{var_name}': the per-dispatch parameters at @binding({DISPATCH_PARAMS_BINDING}) are read-only"
                    )));
                }
                params_size = layouter[var.ty].size;
                BindingKind::DispatchParams
            }
            naga::AddressSpace::Storage { access } => {
                if access.contains(naga::StorageAccess::STORE) {
                    BindingKind::StorageReadWrite
                } else {
                    BindingKind::StorageRead
                }
            }
            naga::AddressSpace::Handle => match module.types[var.ty].inner {
                naga::TypeInner::Image { class: naga::ImageClass::Storage { .. }, .. } => BindingKind::StorageImage,
                _ => {
                    return Err(GpuError::Shader(format!(
                    "shaders/{name}.wgsl: '{var_name}': sampled textures and samplers are not supported by this layer"
                )))
                }
            },
            _ => continue,
        };
        let rb = var
            .binding
            .as_ref()
            .ok_or_else(|| GpuError::Shader(format!("shaders/{name}.wgsl: '{var_name}' has no @binding")))?;
        bindings.push(BindingInfo { name: var_name, group: rb.group, binding: rb.binding, kind });
    }
    if let Some(b) = bindings.iter().find(|b| b.group != 0) {
        return Err(GpuError::Shader(format!(
            "shaders/{name}.wgsl: '{}' uses @group({}); kernels use group 0 only",
            b.name, b.group
        )));
    }
    let workgroup_size = ep.workgroup_size;

    let options = naga::back::spv::Options {
        lang_version: (1, 3),
        flags: naga::back::spv::WriterFlags::empty(),
        // Our loops are bounded by construction; the WebGPU guard only costs time here.
        force_loop_bounding: false,
        ..Default::default()
    };
    let pipeline =
        naga::back::spv::PipelineOptions { shader_stage: naga::ShaderStage::Compute, entry_point: "main".into() };
    let spirv = naga::back::spv::write_vec(&module, &info, &options, Some(&pipeline))
        .map_err(|e| GpuError::Shader(format!("shaders/{name}.wgsl: SPIR-V output: {e}")))?;
    Ok(CompiledKernel { spirv, bindings, params_size, workgroup_size })
}

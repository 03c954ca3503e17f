//! Removes the code that a kernel's override constants rule out, before SPIR-V is written.
//!
//! A feature switched off by an override (`if !USE_TEXTURES { return m; }`, `if BIDIRECTIONAL
//! { .. } else { .. }`) is dead once naga has substituted the constants, but naga keeps the
//! branch in the module. lavapipe inlines every call before it folds constants, so a dead
//! branch that calls a sampler still costs its whole compile: the Metropolis start kernel, which
//! holds the path sampler's chains beside the bidirectional ones, took 1.4-1.9 s to build with
//! the dead branch and 0.85-0.94 s without it (Cornell box, warm shader cache).
//!
//! The pass replaces an `if` whose condition is a constant by the branch it takes, drops what
//! follows a statement that always leaves its block, and then compacts the module, which drops
//! the functions no longer called. Only literal conditions are decided: naga lowers `a && b`
//! to an `if` that stores into a local variable, so a feature test is written on its own, as
//! `if FEATURE { if rest { .. } }`, to be pruned.

use naga::{Arena, Block, Constant, Expression, Handle, Literal, Module, Statement};

/// Prunes every function and entry point of `module` (override constants already applied).
pub fn prune_constant_branches(module: &mut Module) {
    let Module { functions, entry_points, constants, global_expressions, .. } = module;
    let all = functions.iter_mut().map(|(_, f)| f).chain(entry_points.iter_mut().map(|ep| &mut ep.function));
    for function in all {
        let decide = |e| constant_bool(&function.expressions, e, constants, global_expressions);
        prune_block(&mut function.body, &decide);
        // Names of `let` values (debug names only, which the SPIR-V is written without): compaction
        // keeps a named value alive, and one in a pruned branch may be the result of a call it
        // removed with the branch.
        function.named_expressions.clear();
    }
    naga::compact::compact(module, naga::compact::KeepUnused::No);
}

/// The value of a boolean expression that is a literal or names a constant.
fn constant_bool(
    expressions: &Arena<Expression>,
    e: Handle<Expression>,
    constants: &Arena<Constant>,
    globals: &Arena<Expression>,
) -> Option<bool> {
    let literal = |expr: &Expression| match *expr {
        Expression::Literal(Literal::Bool(b)) => Some(b),
        _ => None,
    };
    match expressions[e] {
        Expression::Constant(c) => literal(&globals[constants[c].init]),
        ref other => literal(other),
    }
}

/// Prunes `block` in place; returns whether it always leaves (returns, breaks, continues or
/// discards) before its end.
fn prune_block(block: &mut Block, decide: &dyn Fn(Handle<Expression>) -> Option<bool>) -> bool {
    for i in 0..block.len() {
        let statement = &mut block[i];
        if let Statement::If { condition, accept, reject } = statement {
            if let Some(taken) = decide(*condition) {
                let branch = std::mem::take(if taken { accept } else { reject });
                *statement = Statement::Block(branch);
            }
        }
        let leaves = match &mut block[i] {
            Statement::Block(inner) => prune_block(inner, decide),
            Statement::If { accept, reject, .. } => {
                let a = prune_block(accept, decide);
                let r = prune_block(reject, decide);
                a && r
            }
            Statement::Switch { cases, .. } => {
                for case in cases.iter_mut() {
                    prune_block(&mut case.body, decide);
                }
                false
            }
            Statement::Loop { body, continuing, .. } => {
                prune_block(body, decide);
                prune_block(continuing, decide);
                false
            }
            Statement::Return { .. } | Statement::Kill | Statement::Break | Statement::Continue => true,
            _ => false,
        };
        if leaves {
            block.cull(i + 1..);
            return true;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::prune_constant_branches;
    use naga::valid::{Capabilities, ValidationFlags, Validator};

    // `feature_code` is called only where FEATURE is true: after a return in `pick` and in a
    // branch of `main`.
    const SOURCE: &str = "
        override FEATURE: bool = false;
        @group(0) @binding(0) var<storage, read_write> out: array<u32>;
        fn feature_code() -> u32 { return 7u; }
        fn pick(x: u32) -> u32 {
            if !FEATURE { return x; }
            return feature_code();
        }
        @compute @workgroup_size(1)
        fn main() {
            if FEATURE { out[1] = feature_code(); } else { out[1] = 2u; }
            if out[2] > 1u { out[2] = 3u; }
            out[0] = pick(out[0]);
        }";

    fn validate(module: &naga::Module) -> naga::valid::ModuleInfo {
        Validator::new(ValidationFlags::all(), Capabilities::empty()).validate(module).unwrap()
    }

    /// The module with FEATURE set, pruned and validated again.
    fn pruned(feature: bool) -> naga::Module {
        let module = naga::front::wgsl::parse_str(SOURCE).unwrap();
        let info = validate(&module);
        let constants = [("FEATURE".to_string(), if feature { 1.0 } else { 0.0 })].into_iter().collect();
        let entry = Some((naga::ShaderStage::Compute, "main"));
        let (module, _) = naga::back::pipeline_constants::process_overrides(&module, &info, entry, &constants).unwrap();
        let mut module = module.into_owned();
        prune_constant_branches(&mut module);
        validate(&module);
        module
    }

    fn has_function(module: &naga::Module, name: &str) -> bool {
        module.functions.iter().any(|(_, f)| f.name.as_deref() == Some(name))
    }

    fn ifs(block: &naga::Block) -> usize {
        block
            .iter()
            .map(|s| match s {
                naga::Statement::If { accept, reject, .. } => 1 + ifs(accept) + ifs(reject),
                naga::Statement::Block(inner) => ifs(inner),
                _ => 0,
            })
            .sum()
    }

    #[test]
    fn a_feature_switched_off_leaves_none_of_its_code() {
        let off = pruned(false);
        assert!(!has_function(&off, "feature_code"));
        // The runtime test stays; the feature's two are gone.
        assert_eq!(ifs(&off.entry_points[0].function.body), 1);
        let on = pruned(true);
        assert!(has_function(&on, "feature_code"));
        assert_eq!(ifs(&on.entry_points[0].function.body), 1);
    }
}

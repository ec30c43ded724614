//! The generated kernels checked as code: each pass's operation count (what `tson bench` counts
//! the kernel's work by) against the module itself, parsed by naga and walked with the calls it
//! makes; and the generated code against its golden copy, so that any change to it shows as a diff.

use std::path::PathBuf;

use naga::{BinaryOperator, Expression, Handle, Literal, MathFunction, Module, ScalarKind, Statement, TypeInner};

use super::codegen::{Ops, PassOps};
use super::{batch, colour, grey};
use crate::fit::{Design, FitConfig, FitModel, Form, ModelChoice, Refine, Solver};

/// What evaluating `function` costs, following its calls; `args` are what is known of its
/// arguments (constant booleans), so that branches on them count only the side taken. Other
/// branches count both sides.
struct Counter {
    module: Module,
    info: naga::valid::ModuleInfo,
}

impl Counter {
    fn new(source: &str) -> Counter {
        let module = naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{}", e.emit_to_string(source)));
        let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
            .validate(&module)
            .expect("the generated module validates");
        Counter { module, info }
    }

    fn function(&self, name: &str) -> Handle<naga::Function> {
        self.module
            .functions
            .iter()
            .find(|(_, f)| f.name.as_deref() == Some(name))
            .map(|(h, _)| h)
            .unwrap_or_else(|| panic!("no function {name}"))
    }

    fn ops_of(&self, name: &str, args: &[Option<bool>]) -> Ops {
        self.ops(self.function(name), args)
    }

    fn ops(&self, handle: Handle<naga::Function>, args: &[Option<bool>]) -> Ops {
        let f = &self.module.functions[handle];
        self.block(handle, &f.body, args)
    }

    /// A boolean the expression is known to be: a module constant, a literal, a known argument.
    fn known(&self, handle: Handle<naga::Function>, e: Handle<Expression>, args: &[Option<bool>]) -> Option<bool> {
        let f = &self.module.functions[handle];
        match &f.expressions[e] {
            Expression::Literal(Literal::Bool(b)) => Some(*b),
            Expression::Constant(c) => match self.module.global_expressions[self.module.constants[*c].init] {
                Expression::Literal(Literal::Bool(b)) => Some(b),
                _ => None,
            },
            Expression::FunctionArgument(i) => args.get(*i as usize).copied().flatten(),
            Expression::Unary { op: naga::UnaryOperator::LogicalNot, expr } => {
                self.known(handle, *expr, args).map(|b| !b)
            }
            _ => None,
        }
    }

    fn lanes(&self, handle: Handle<naga::Function>, e: Handle<Expression>) -> (usize, bool) {
        match self.info[handle][e].ty.inner_with(&self.module.types) {
            TypeInner::Scalar(s) => (1, s.kind == ScalarKind::Float),
            TypeInner::Vector { size, scalar } => (*size as usize, scalar.kind == ScalarKind::Float),
            _ => (0, false),
        }
    }

    fn block(&self, handle: Handle<naga::Function>, block: &naga::Block, args: &[Option<bool>]) -> Ops {
        let f = &self.module.functions[handle];
        let mut ops = Ops::default();
        for statement in block.iter() {
            match statement {
                Statement::Emit(range) => {
                    for e in range.clone() {
                        match &f.expressions[e] {
                            Expression::Binary { op, .. } => {
                                let (lanes, float) = self.lanes(handle, e);
                                let arithmetic = matches!(
                                    op,
                                    BinaryOperator::Add
                                        | BinaryOperator::Subtract
                                        | BinaryOperator::Multiply
                                        | BinaryOperator::Divide
                                );
                                if arithmetic && float {
                                    ops.flops += lanes;
                                }
                            }
                            Expression::Math { fun: MathFunction::Exp, .. } => ops.exps += self.lanes(handle, e).0,
                            Expression::Math { fun: MathFunction::Dot, arg, .. } => {
                                ops.flops += 2 * self.lanes(handle, *arg).0 - 1
                            }
                            _ => {}
                        }
                    }
                }
                Statement::Block(b) => ops += self.block(handle, b, args),
                Statement::If { condition, accept, reject } => match self.known(handle, *condition, args) {
                    Some(true) => ops += self.block(handle, accept, args),
                    Some(false) => ops += self.block(handle, reject, args),
                    None => ops += self.block(handle, accept, args) + self.block(handle, reject, args),
                },
                Statement::Loop { body, continuing, .. } => {
                    ops += self.block(handle, body, args) + self.block(handle, continuing, args)
                }
                Statement::Call { function, arguments, .. } => {
                    let known: Vec<Option<bool>> = arguments.iter().map(|&a| self.known(handle, a, args)).collect();
                    ops += self.ops(*function, &known);
                }
                _ => {}
            }
        }
        ops
    }
}

fn design(n: usize, interreflection: bool) -> Design {
    Design::new(&crate::plan::paper69()[..n], Form::Scaled, interreflection)
}

fn config(model: ModelChoice, solver: Solver) -> FitConfig {
    super::gpu_config(&FitConfig { model, solver, refine: Refine::BestStart, ..Default::default() })
}

/// The per-observation and per-pass operations of `pass` in the modules generated for designs of
/// 5 and 6 observations.
fn measured(source: impl Fn(&Design) -> String, pass: &str, args: &[Option<bool>], interreflection: bool) -> PassOps {
    let (five, six) = (design(5, interreflection), design(6, interreflection));
    let (a, b) = (Counter::new(&source(&five)).ops_of(pass, args), Counter::new(&source(&six)).ops_of(pass, args));
    let per_observation = Ops { flops: b.flops - a.flops, exps: b.exps - a.exps };
    let per_pass = Ops { flops: a.flops - 5 * per_observation.flops, exps: a.exps - 5 * per_observation.exps };
    PassOps { per_observation, per_pass }
}

#[test]
fn each_pass_counts_the_operations_its_generated_code_runs() {
    for interreflection in [false, true] {
        for weights in [false, true] {
            let grey_source = |model: ModelChoice, solver: Solver| {
                move |d: &Design| grey::kernel_source(d, &config(model, solver), weights, false)
            };
            for (model, name) in [
                (FitModel::Tson, "normal_tson"),
                (FitModel::OrenNayar, "normal_on"),
                (FitModel::Lambert, "normal_lambert"),
            ] {
                let described = grey::normal_pass(model, interreflection).ops(weights);
                let code = measured(grey_source(ModelChoice::Fixed(model), Solver::Plain), name, &[], interreflection);
                assert_eq!(described, code, "{name}, weights {weights}, interreflection {interreflection}");
            }
            for (model, name) in [(FitModel::Tson, "sums_full_tson"), (FitModel::OrenNayar, "sums_full_on")] {
                let described = grey::sums_full_pass(model == FitModel::Tson, interreflection).ops(weights);
                let code =
                    measured(grey_source(ModelChoice::Fixed(model), Solver::Separable), name, &[], interreflection);
                assert_eq!(described, code, "{name}, weights {weights}, interreflection {interreflection}");
            }
            // The start scan, generated with its literals: the count `kernel_ops` reports.
            let d = design(6, interreflection);
            let c = config(ModelChoice::Fixed(FitModel::Tson), Solver::Plain);
            let reported = grey::kernel_ops(&d, &c, weights).start_scan.expect("an unrolled scan");
            let code =
                Counter::new(&grey::kernel_source(&d, &c, weights, false)).ops_of("start_sums", &[None, Some(true)]);
            assert_eq!(reported, code, "start_sums, weights {weights}, interreflection {interreflection}");
            for (pass, described) in colour::passes(interreflection) {
                let source =
                    |d: &Design| colour::kernel_source(d, &config(ModelChoice::Auto, Solver::Plain), weights, false);
                let code = measured(source, pass, &[], interreflection);
                assert_eq!(
                    described.ops(weights),
                    code,
                    "{pass}, weights {weights}, interreflection {interreflection}"
                );
            }
        }
    }
    // The count the bench uses: TSON's normal-equation pass without weights.
    let ops = grey::normal_pass(FitModel::Tson, false).ops(false).per_observation;
    assert_eq!(ops, Ops { flops: 38, exps: 1 });
}

/// The generated part of each kernel (everything but the shader files it is compiled with) for a
/// design of the paper's first four captures, against `engine/tests/golden/`. `TSON_BLESS=1`
/// writes the new code there; the test then shows the change as a diff of those files.
#[test]
fn the_generated_kernels_match_their_golden_copies() {
    let golden = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let d = design(4, false);
    let generated_part = |source: String| {
        let start = source.find("// ---- generated for this batch").expect("the generated part");
        let end = source.find(crate::gpu::shaders::FIT_COMMON).expect("the kernel files after it");
        source[start..end].to_string()
    };
    let cases = [
        (
            "fit-tson-plain.wgsl",
            grey::kernel_source(&d, &config(ModelChoice::Fixed(FitModel::Tson), Solver::Plain), false, false),
        ),
        ("fit-auto-weights.wgsl", grey::kernel_source(&d, &config(ModelChoice::Auto, Solver::Plain), true, false)),
        (
            "fit-auto-masked.wgsl",
            grey::kernel_source_with(
                &d,
                &config(ModelChoice::Auto, Solver::Plain),
                batch::Weighting::Masked,
                false,
                super::codegen::ObservationCode::Unrolled,
            ),
        ),
        (
            "fit-rgb-tson-weights.wgsl",
            colour::kernel_source(&d, &config(ModelChoice::Fixed(FitModel::Tson), Solver::Plain), true, false),
        ),
        (
            "fit-rgb-tson-masked.wgsl",
            colour::kernel_source_with(
                &d,
                &config(ModelChoice::Fixed(FitModel::Tson), Solver::Plain),
                batch::Weighting::Masked,
                false,
            ),
        ),
    ];
    let bless = std::env::var_os("TSON_BLESS").is_some();
    let mut changed = Vec::new();
    for (file, source) in cases {
        let code = generated_part(source);
        let path = golden.join(file);
        if bless {
            std::fs::create_dir_all(&golden).unwrap();
            std::fs::write(&path, &code).unwrap();
            continue;
        }
        let expected = std::fs::read_to_string(&path).unwrap_or_default();
        if expected != code {
            let first = expected.lines().zip(code.lines()).position(|(a, b)| a != b).unwrap_or(0);
            changed.push(format!(
                "{file}: differs from line {}: golden `{}`, generated `{}`",
                first + 1,
                expected.lines().nth(first).unwrap_or(""),
                code.lines().nth(first).unwrap_or("")
            ));
        }
    }
    assert!(
        changed.is_empty(),
        "the generated kernels changed (rerun with TSON_BLESS=1 to accept, then review the diff of engine/tests/golden/):\n{}",
        changed.join("\n")
    );
}

//! The fit kernels' code generation: each observation pass is described once, as a few statements
//! over small expressions (`Expr`, `Stmt`, `Pass`), and that description yields both its WGSL —
//! one block per observation with the design's constants as literals, or a loop over the
//! observation buffer — and what it costs (`Ops`: the multiplies, adds, subtracts and divides, and
//! the exps), which `tson bench` counts the kernel's work by. A test checks each count against
//! the generated module itself (engine/tests/gpu_kernels.rs).
//!
//! Without weights every weight is 1: the description's `Expr::Weight` is left out of the products
//! it is in, and the statements that only weights need are not generated, so the code and its
//! count are what runs.

use std::fmt::Write as _;
use std::ops::{Add, AddAssign, Mul, Sub};

use crate::fit::{Design, FitConfig, ModelChoice, Refine, SIGMA_MAX};

/// Above this many observations the passes are loops over a buffer.
pub const UNROLL_MAX: usize = 256;

/// What code costs in the operations the bench counts: f32 multiplies, adds, subtracts and divides
/// (a vector's lanes each one; lavapipe fuses no multiply-add, so each is an instruction there),
/// and exps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Ops {
    pub flops: usize,
    pub exps: usize,
}

impl Ops {
    pub const fn flops(flops: usize) -> Ops {
        Ops { flops, exps: 0 }
    }
}

impl Add for Ops {
    type Output = Ops;
    fn add(self, o: Ops) -> Ops {
        Ops { flops: self.flops + o.flops, exps: self.exps + o.exps }
    }
}

impl AddAssign for Ops {
    fn add_assign(&mut self, o: Ops) {
        *self = *self + o;
    }
}

impl Mul<usize> for Ops {
    type Output = Ops;
    fn mul(self, n: usize) -> Ops {
        Ops { flops: self.flops * n, exps: self.exps * n }
    }
}

/// An f32 literal as WGSL writes it.
pub(crate) fn lit(x: f64) -> String {
    format!("{:e}", x as f32)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    /// A comparison: no flop.
    Greater,
}

impl BinOp {
    fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Greater => ">",
        }
    }

    fn precedence(self) -> u8 {
        match self {
            BinOp::Greater => 0,
            BinOp::Add | BinOp::Sub => 1,
            BinOp::Mul | BinOp::Div => 2,
        }
    }
}

/// An expression of a pass. `width` is its lanes: 1 for f32, 3 for a colour's vec3.
#[derive(Clone, Debug)]
pub(crate) enum Expr {
    /// A name bound earlier: a variable, a parameter, a field (`xhat.x`).
    Name(String, usize),
    Lit(f64),
    /// The observation's weight as the kernel loaded it (of `width` lanes): the root weight √w in
    /// the single-channel kernel, w in the colour kernel; 1, and left out, in a batch without
    /// weights.
    Weight(usize),
    /// The sum of a colour weight's lanes, w.x + w.y + w.z: 3 without weights.
    WeightSum,
    /// −e: a sign flip, no flop.
    Neg(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// A function of the model or a builtin, with what one call costs and the lanes it returns.
    Call {
        name: &'static str,
        args: Vec<Expr>,
        cost: Ops,
        width: usize,
    },
}

/// A scalar name.
pub(crate) fn v(name: &str) -> Expr {
    Expr::Name(name.to_string(), 1)
}

/// A vec3 name.
pub(crate) fn v3(name: &str) -> Expr {
    Expr::Name(name.to_string(), 3)
}

pub(crate) fn lit_expr(x: f64) -> Expr {
    Expr::Lit(x)
}

/// e.x + e.y + e.z of a vec3 name.
pub(crate) fn lane_sum(name: &str) -> Expr {
    let lane = |l: &str| Expr::Name(format!("{name}.{l}"), 1);
    lane("x") + lane("y") + lane("z")
}

pub(crate) fn neg(e: Expr) -> Expr {
    Expr::Neg(Box::new(e))
}

pub(crate) fn call(name: &'static str, args: Vec<Expr>, cost: Ops, width: usize) -> Expr {
    Expr::Call { name, args, cost, width }
}

impl Add for Expr {
    type Output = Expr;
    fn add(self, o: Expr) -> Expr {
        Expr::Bin(BinOp::Add, Box::new(self), Box::new(o))
    }
}

impl Sub for Expr {
    type Output = Expr;
    fn sub(self, o: Expr) -> Expr {
        Expr::Bin(BinOp::Sub, Box::new(self), Box::new(o))
    }
}

impl Mul for Expr {
    type Output = Expr;
    fn mul(self, o: Expr) -> Expr {
        Expr::Bin(BinOp::Mul, Box::new(self), Box::new(o))
    }
}

impl std::ops::Div for Expr {
    type Output = Expr;
    fn div(self, o: Expr) -> Expr {
        Expr::Bin(BinOp::Div, Box::new(self), Box::new(o))
    }
}

impl Expr {
    pub(crate) fn greater(self, o: Expr) -> Expr {
        Expr::Bin(BinOp::Greater, Box::new(self), Box::new(o))
    }

    /// The expression with the weights of a batch without weights left out: w·x is x.
    fn simplified(&self, weights: bool) -> Expr {
        match self {
            Expr::Bin(BinOp::Mul, a, b) if !weights => {
                let (a, b) = (a.simplified(weights), b.simplified(weights));
                match (a, b) {
                    (Expr::Weight(_), x) | (x, Expr::Weight(_)) => x,
                    (a, b) => Expr::Bin(BinOp::Mul, Box::new(a), Box::new(b)),
                }
            }
            Expr::Bin(op, a, b) => Expr::Bin(*op, Box::new(a.simplified(weights)), Box::new(b.simplified(weights))),
            Expr::WeightSum if !weights => Expr::Lit(3.0),
            Expr::Neg(e) => Expr::Neg(Box::new(e.simplified(weights))),
            // dot(w, x) of unit weights is the sum of x's lanes.
            Expr::Call { name: "dot", args, .. }
                if !weights && matches!(args[0], Expr::Weight(_)) && matches!(args[1], Expr::Name(..)) =>
            {
                let Expr::Name(n, _) = &args[1] else { unreachable!() };
                lane_sum(n)
            }
            Expr::Call { name, args, cost, width } => Expr::Call {
                name,
                args: args.iter().map(|a| a.simplified(weights)).collect(),
                cost: *cost,
                width: *width,
            },
            other => other.clone(),
        }
    }

    fn width(&self) -> usize {
        match self {
            Expr::Name(_, w) | Expr::Weight(w) | Expr::Call { width: w, .. } => *w,
            Expr::Lit(_) | Expr::WeightSum => 1,
            Expr::Neg(e) => e.width(),
            Expr::Bin(BinOp::Greater, a, b) | Expr::Bin(_, a, b) => a.width().max(b.width()),
        }
    }

    /// What evaluating it costs (after `simplified`).
    fn cost(&self) -> Ops {
        match self {
            Expr::Name(..) | Expr::Lit(_) => Ops::default(),
            // A weight left in the code is one of the batch's: a read, no arithmetic.
            Expr::Weight(_) => Ops::default(),
            Expr::WeightSum => Ops::flops(2),
            Expr::Neg(e) => e.cost(),
            Expr::Bin(op, a, b) => {
                let own = if *op == BinOp::Greater { Ops::default() } else { Ops::flops(self.width()) };
                own + a.cost() + b.cost()
            }
            Expr::Call { args, cost, .. } => args.iter().fold(*cost, |c, a| c + a.cost()),
        }
    }

    /// The WGSL of the expression as a batch with or without weights runs it, and its cost.
    pub fn wgsl(&self, weights: bool) -> (String, Ops) {
        let e = self.simplified(weights);
        let mut s = String::new();
        e.write(&mut s, "w");
        (s, e.cost())
    }

    fn write(&self, out: &mut String, weight: &str) {
        match self {
            Expr::Name(n, _) => out.push_str(n),
            Expr::Lit(x) => out.push_str(&lit(*x)),
            Expr::Weight(_) => out.push_str(weight),
            Expr::WeightSum => {
                let _ = write!(out, "({weight}.x + {weight}.y + {weight}.z)");
            }
            Expr::Neg(e) => {
                out.push('-');
                let atomic = matches!(**e, Expr::Name(..) | Expr::Lit(_) | Expr::Call { .. });
                if atomic {
                    e.write(out, weight);
                } else {
                    out.push('(');
                    e.write(out, weight);
                    out.push(')');
                }
            }
            Expr::Bin(op, a, b) => {
                let paren = |e: &Expr, strict: bool| match e {
                    Expr::Bin(inner, ..) => {
                        if strict {
                            inner.precedence() <= op.precedence()
                        } else {
                            inner.precedence() < op.precedence()
                        }
                    }
                    _ => false,
                };
                let side = |out: &mut String, e: &Expr, strict: bool| {
                    if paren(e, strict) {
                        out.push('(');
                        e.write(out, weight);
                        out.push(')');
                    } else {
                        e.write(out, weight);
                    }
                };
                side(out, a, false);
                let _ = write!(out, " {} ", op.symbol());
                side(out, b, true);
            }
            Expr::Call { name, args, .. } => {
                out.push_str(name);
                out.push('(');
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        out.push_str(", ");
                    }
                    a.write(out, weight);
                }
                out.push(')');
            }
        }
    }
}

/// A statement of a pass.
#[derive(Clone, Debug)]
pub(crate) enum Stmt {
    /// `let name = e;`
    Let(String, Expr),
    /// `var name = e;`
    Var(String, Expr),
    /// `name = e;`
    Assign(String, Expr),
    /// `target += e;`, the target of `width` lanes (an add per lane).
    Accumulate(String, usize, Expr),
    /// `if (cond) { … }`: a branch at run time, costed as if taken.
    If(&'static str, Vec<Stmt>),
    /// Statements that only a batch with weights needs.
    Weighted(Vec<Stmt>),
    /// Statements that only a batch without weights needs.
    Unweighted(Vec<Stmt>),
}

/// `let name = e;`
pub(crate) fn let_(name: &str, e: Expr) -> Stmt {
    Stmt::Let(name.to_string(), e)
}

/// `name += e` of a scalar variable.
pub(crate) fn add_to(name: &str, e: Expr) -> Stmt {
    Stmt::Accumulate(name.to_string(), 1, e)
}

/// `t.field += e` of a scalar field.
pub(crate) fn acc(field: &str, e: Expr) -> Stmt {
    Stmt::Accumulate(format!("t.{field}"), 1, e)
}

/// `t.field += e` of a vec3 field.
pub(crate) fn acc3(field: &str, e: Expr) -> Stmt {
    Stmt::Accumulate(format!("t.{field}"), 3, e)
}

impl Stmt {
    fn cost(&self, weights: bool) -> Ops {
        match self {
            Stmt::Let(_, e) | Stmt::Var(_, e) | Stmt::Assign(_, e) => e.simplified(weights).cost(),
            Stmt::Accumulate(_, width, e) => {
                let e = e.simplified(weights);
                Ops::flops(e.width().max(*width)) + e.cost()
            }
            Stmt::If(_, body) => cost_of(body, weights),
            Stmt::Weighted(body) if weights => cost_of(body, weights),
            Stmt::Unweighted(body) if !weights => cost_of(body, weights),
            Stmt::Weighted(_) | Stmt::Unweighted(_) => Ops::default(),
        }
    }

    fn write(&self, out: &mut String, indent: &str, weights: bool, weight: &str) {
        let expr = |e: &Expr| {
            let mut s = String::new();
            e.simplified(weights).write(&mut s, weight);
            s
        };
        match self {
            Stmt::Let(n, e) => {
                let _ = writeln!(out, "{indent}let {n} = {};", expr(e));
            }
            Stmt::Var(n, e) => {
                let _ = writeln!(out, "{indent}var {n} = {};", expr(e));
            }
            Stmt::Assign(n, e) => {
                let _ = writeln!(out, "{indent}{n} = {};", expr(e));
            }
            Stmt::Accumulate(t, _, e) => {
                let _ = writeln!(out, "{indent}{t} += {};", expr(e));
            }
            Stmt::If(cond, body) if body.len() == 1 && !matches!(body[0], Stmt::If(..)) => {
                let mut inner = String::new();
                body[0].write(&mut inner, "", weights, weight);
                let _ = writeln!(out, "{indent}if ({cond}) {{ {} }}", inner.trim_end());
            }
            Stmt::If(cond, body) => {
                let _ = writeln!(out, "{indent}if ({cond}) {{");
                for s in body {
                    s.write(out, &format!("{indent}    "), weights, weight);
                }
                let _ = writeln!(out, "{indent}}}");
            }
            Stmt::Weighted(body) | Stmt::Unweighted(body) => {
                if matches!(self, Stmt::Weighted(_)) == weights {
                    for s in body {
                        s.write(out, indent, weights, weight);
                    }
                }
            }
        }
    }
}

pub(crate) fn cost_of(stmts: &[Stmt], weights: bool) -> Ops {
    stmts.iter().map(|s| s.cost(weights)).fold(Ops::default(), Add::add)
}

pub(crate) fn write_all(out: &mut String, stmts: &[Stmt], indent: &str, weights: bool, weight: &str) {
    for s in stmts {
        s.write(out, indent, weights, weight);
    }
}

/// How a pass gets each observation's constants. (A loop over a module-scope constant array was
/// also measured: far slower on lavapipe, which copies the array per invocation.)
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObservationCode {
    /// One block per observation with its constants as literals.
    Unrolled,
    /// A loop over the observation storage buffer.
    Buffer,
}

/// An observation pass: `fn {signature} -> {returns}` accumulating into `var t: {returns}`.
/// Every observation binds `w` (its weight, with weights), `y` (its value), `ts` and `on` (its
/// Torrance–Sparrow and Oren–Nayar terms, the design's factor folded in) before `body`.
pub(crate) struct Pass {
    pub signature: String,
    pub returns: &'static str,
    /// Once per pass, before the observations: what depends on the parameters only.
    pub per_pass: Vec<Stmt>,
    /// Per observation.
    pub body: Vec<Stmt>,
    /// Once per pass, after the observations, before `return t;`.
    pub finish: Vec<Stmt>,
}

/// What a pass costs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PassOps {
    /// Per observation.
    pub per_observation: Ops,
    /// Once per pass (before and after the observations).
    pub per_pass: Ops,
}

impl Pass {
    pub fn ops(&self, weights: bool) -> PassOps {
        PassOps {
            per_observation: cost_of(&self.body, weights),
            per_pass: cost_of(&self.per_pass, weights) + cost_of(&self.finish, weights),
        }
    }

    /// The pass's WGSL for `design`, its observations as `code` says.
    pub fn write(&self, out: &mut String, design: &Design, code: ObservationCode, weights: bool) {
        let _ = writeln!(out, "fn {} -> {} {{\n    var t: {};", self.signature, self.returns, self.returns);
        write_all(out, &self.per_pass, "    ", weights, "w");
        // The observation's weight, where the batch has weights.
        let weight = |j: &str| if weights { format!("        let w = weight({j});\n") } else { String::new() };
        match code {
            ObservationCode::Buffer => {
                let _ = writeln!(out, "    for (var j = 0u; j < N_OBS; j++) {{");
                let i = "        ";
                out.push_str(&weight("j"));
                let _ = writeln!(out, "{i}let y = YS[j];");
                let _ = writeln!(out, "{i}let o0 = observation(j, 0u);\n{i}let o1 = observation(j, 1u);");
                let _ = writeln!(out, "{i}let ts = TsTerms(o0.x, o0.y);\n{i}let on = OnTerms(o0.z, o0.w, o1.x);");
                write_all(out, &self.body, i, weights, "w");
                out.push_str("    }\n");
            }
            ObservationCode::Unrolled => {
                for (j, g) in design.geometry.iter().enumerate() {
                    let f = design.factor[j];
                    let i = "        ";
                    out.push_str("    {\n");
                    out.push_str(&weight(&format!("{j}u")));
                    let _ = writeln!(out, "{i}let y = YS[{j}u];");
                    let _ = writeln!(
                        out,
                        "{i}let ts = TsTerms({}, {});\n{i}let on = OnTerms({}, {}, {});",
                        lit(f * g.ts.gain),
                        lit(g.ts.theta_a2),
                        lit(f * g.on.c),
                        lit(f * g.on.e),
                        lit(f * g.on.ir),
                    );
                    write_all(out, &self.body, i, weights, "w");
                    out.push_str("    }\n");
                }
            }
        }
        write_all(out, &self.finish, "    ", weights, "w");
        out.push_str("    return t;\n}\n\n");
    }
}

// ---- The model's functions as the passes call them (shaders/torrance_sparrow.wgsl,
// shaders/oren_nayar.wgsl), with what one call costs.

/// S from its terms and the σ-only exponent scale −1/(2σ²): t.gain · exp(t.θa² · scale).
pub(crate) fn torrance_sparrow_of(ts: Expr, exponent_scale: Expr) -> Expr {
    call("torrance_sparrow_of", vec![ts, exponent_scale], Ops { flops: 2, exps: 1 }, 1)
}

/// −1/(2σ²), once per pass.
pub(crate) fn torrance_sparrow_exponent_scale(sigma: Expr) -> Expr {
    call("torrance_sparrow_exponent_scale", vec![sigma], Ops::flops(2), 1)
}

/// ∂S/∂σ from S: S · (t.θa² · scale), scale = 1/σ³ (or a parameter in front of it divided by σ³).
pub(crate) fn torrance_sparrow_dsigma_of(s: Expr, ts: Expr, scale_per_sigma3: Expr) -> Expr {
    call("torrance_sparrow_dsigma_of", vec![s, ts, scale_per_sigma3], Ops::flops(2), 1)
}

/// D from its terms and σ-only factors: c·u.c + e·u.e (+ ir·u.ir).
pub(crate) fn oren_nayar_of(on: Expr, factors: Expr, interreflection: bool) -> Expr {
    let flops = if interreflection { 5 } else { 3 };
    call("oren_nayar_of", vec![on, factors, v("INTERREFLECTION")], Ops::flops(flops), 1)
}

/// D's σ-only factors at σ.
pub(crate) fn oren_nayar_factors(sigma: Expr, interreflection: bool) -> Expr {
    let flops = if interreflection { 9 } else { 7 };
    call("oren_nayar_factors", vec![sigma, v("INTERREFLECTION")], Ops::flops(flops), 1)
}

/// ∂D/∂σ's σ-only factors at σ.
pub(crate) fn oren_nayar_dsigma_factors(sigma: Expr, interreflection: bool) -> Expr {
    let flops = if interreflection { 17 } else { 12 };
    call("oren_nayar_dsigma_factors", vec![sigma, v("INTERREFLECTION")], Ops::flops(flops), 1)
}

/// Factors each multiplied by `scale`.
pub(crate) fn oren_nayar_scaled(factors: Expr, scale: Expr) -> Expr {
    call("oren_nayar_scaled", vec![factors, scale], Ops::flops(3), 1)
}

/// The dot product of two vec3.
pub(crate) fn dot3(a: Expr, b: Expr) -> Expr {
    call("dot", vec![a, b], Ops::flops(5), 1)
}

// ---- Pieces both kernels share.

/// The constants of a batch that both fit kernels read.
pub(crate) fn batch_constants(design: &Design, config: &FitConfig, has_weights: bool, per_fit: bool) -> String {
    let model = match config.model {
        ModelChoice::Auto => crate::constants::FIT_MODEL_AUTO,
        ModelChoice::Fixed(f) => f.code(),
    };
    let starts: Vec<String> = config.sigma_starts.iter().map(|&s| lit(s)).collect();
    format!(
        "// ---- generated for this batch by engine/src/gpu/fit/\n\
         const N_OBS: u32 = {}u;\nconst HAS_WEIGHTS: bool = {has_weights};\nconst GEOMETRY_PER_FIT: bool = {per_fit};\n\
         const INTERREFLECTION: bool = {};\nconst SIGMA_MIN: f32 = {};\nconst SIGMA_MAX: f32 = {};\n\
         const N_STARTS: u32 = {}u;\nconst STARTS = array<f32, {}>({});\nconst REFINE_ALL: bool = {};\n\
         const MAX_ITERATIONS: u32 = {}u;\nconst XTOL: f32 = {};\nconst FTOL: f32 = {};\n\
         const FIT_MODEL: u32 = {model}u;\nconst LOBE_PROBE: bool = {};\n\n",
        design.len(),
        design.interreflection,
        lit(config.sigma_min),
        lit(SIGMA_MAX),
        starts.len(),
        starts.len(),
        starts.join(", "),
        config.refine == Refine::AllStarts,
        config.max_iterations,
        lit(config.xtol),
        lit(config.ftol),
        config.lobe_probe,
    )
}

/// The observation code of the passes a batch calls: unrolled with the shared design's constants,
/// unless the design is too long or every fit has its own (near field).
pub(crate) fn hot_code(design: &Design, per_fit: bool) -> ObservationCode {
    if design.len() <= UNROLL_MAX && !per_fit {
        ObservationCode::Unrolled
    } else {
        ObservationCode::Buffer
    }
}

/// A tile's rows (observations, or channels × observations) on the device are in quads: four
/// rows interleaved, row r of fit i at 4·((r / 4)·count + i) + r % 4 (the last quad's missing
/// rows 0), so that an invocation reads four values of its fit in one vector load. lavapipe
/// reads a storage buffer lane by lane, a branch per lane and per component, so four values a
/// read cost little more than one.
pub(crate) fn quads(rows: usize) -> usize {
    rows.div_ceil(4)
}

/// The WGSL of a fit's row r.
pub(crate) type RowWgsl<'a> = &'a dyn Fn(usize) -> String;

/// What `quad_loads` loads besides the values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Loads {
    /// No weights.
    Values,
    /// The weights' buffer, as given (the colour kernel).
    Weights,
    /// The single-channel kernel's root weights: each weight w becomes √w and its value √w·y as
    /// they are loaded, with Σw and the count of w > 0 kept in FIT_WSUM and FIT_N. A weighted sum
    /// Σw·a·b is then the plain sum of the scaled rows' products (√w·a)(√w·b), so that a pass
    /// scales S and D once per observation instead of weighting every product it sums.
    RootWeights,
    /// As `RootWeights` for 0/1 weights that the values carry: a masked value is uploaded as
    /// `MASKED` (weight 0, value 0), any other has weight 1; no weights' buffer is read.
    MaskedValues,
    /// As `Weights` for the colour kernel's 0/1 weights that the values carry, channel by
    /// channel: a masked value is uploaded as `MASKED` (weight 0, value 0), any other has weight
    /// 1; no weights' buffer is read.
    MaskedChannels,
}

/// `body(j)`, the WGSL of one entry j, for every entry: unrolled, each in its own block, up to
/// `UNROLL_MAX` observations; beyond, a loop over j.
fn for_each_entry(out: &mut String, m: usize, body: &dyn Fn(&str) -> String) {
    if m <= UNROLL_MAX {
        for j in 0..m {
            let _ = writeln!(out, "    {{\n        {}\n    }}", body(&format!("{j}u")));
        }
    } else {
        let _ = writeln!(out, "    for (var j = 0u; j < N_OBS; j++) {{\n        {}\n    }}", body("j"));
    }
}

/// What a masked observation's value is uploaded as, where the values carry the masks
/// (`Loads::MaskedValues`, `Loads::MaskedChannels`): −2¹²⁶, which no fitted value reaches (the
/// grey uploads leave values within 2²⁰ of unit magnitude unscaled and scale the others; the
/// colour upload, which never scales, falls back to a weights' buffer where a value exceeds
/// 2²⁰), and which its shortest decimal, the kernel's literal, names exactly.
pub(crate) const MASKED: f32 = -8.507059e37;

/// The generated `fn {name}(i: u32)` that copies fit i's values (and weights) from their quads
/// into the private arrays YS (and WS), as `loads` says: `element(row, j)` is the WGSL of entry
/// j's value, `row(r)` the WGSL of row r, for kernels whose entries gather several rows (a
/// colour's channels). Unrolled up to `UNROLL_MAX` observations; beyond, a loop of scalar reads
/// over j, in which `element` is called for entry 0 and its row r stands for row r + j.
pub(crate) fn quad_loads(
    out: &mut String,
    name: &str,
    m: usize,
    rows: usize,
    loads: Loads,
    element: &dyn Fn(RowWgsl<'_>, usize) -> String,
) {
    let root_weights = matches!(loads, Loads::RootWeights | Loads::MaskedValues);
    if root_weights {
        out.push_str("var<private> FIT_WSUM: f32;\nvar<private> FIT_N: f32;\n\n");
    }
    let _ = writeln!(out, "const N_QUADS: u32 = {}u;\n\nfn {name}(i: u32) {{\n    let n = params.n_fits;", quads(rows));
    let arrays: &[(&str, &str)] = match loads {
        Loads::Weights | Loads::RootWeights => &[("values", "YS"), ("weights", "WS")],
        Loads::Values | Loads::MaskedValues | Loads::MaskedChannels => &[("values", "YS")],
    };
    for &(buffer, array) in arrays {
        if m <= UNROLL_MAX {
            let prefix = &buffer[..1];
            for q in 0..quads(rows) {
                let _ = writeln!(out, "    let {prefix}{q} = {buffer}[{q}u * n + i];");
            }
            let row = |r: usize| format!("{prefix}{}.{}", r / 4, ["x", "y", "z", "w"][r % 4]);
            for j in 0..m {
                let _ = writeln!(out, "    {array}[{j}u] = {};", element(&row, j));
            }
        } else {
            // Entry j's rows at run time: the element's row r stands for row r + j.
            let row = |r: usize| format!("{buffer}[({r}u + j) / 4u * n + i][({r}u + j) % 4u]");
            let _ = writeln!(
                out,
                "    for (var j = 0u; j < N_OBS; j++) {{\n        {array}[j] = {};\n    }}",
                element(&row, 0)
            );
        }
    }
    // A masked value becomes weight 0 and value 0, any other weight 1 (`wrap` makes a literal of
    // the entries' type: f32, or vec3<f32> for a colour's channels).
    let unmask = |j: &str, wrap: &dyn Fn(&str) -> String| {
        format!(
            "let masked = YS[{j}] == {};\n        WS[{j}] = select({}, {}, masked);\n        \
             YS[{j}] = select(YS[{j}], {}, masked);",
            wrap(&lit(MASKED as f64)),
            wrap("1.0"),
            wrap("0.0"),
            wrap("0.0")
        )
    };
    let scalar = |x: &str| x.to_string();
    if root_weights {
        let root = |j: &str| match loads {
            Loads::MaskedValues => {
                format!("{}\n        wsum += WS[{j}];\n        n_valid += WS[{j}];", unmask(j, &scalar))
            }
            _ => format!(
                "let w = WS[{j}];\n        wsum += w;\n        n_valid += select(0.0, 1.0, w > 0.0);\n        \
                 WS[{j}] = sqrt(w);\n        YS[{j}] = WS[{j}] * YS[{j}];"
            ),
        };
        out.push_str("    var wsum = 0.0;\n    var n_valid = 0.0;\n");
        for_each_entry(out, m, &root);
        out.push_str("    FIT_WSUM = wsum;\n    FIT_N = n_valid;\n");
    }
    if loads == Loads::MaskedChannels {
        for_each_entry(out, m, &|j| unmask(j, &|x| format!("vec3<f32>({x})")));
    }
    out.push_str("}\n\n");
}

# Shortcuts for the commands in README.md. just is optional (`cargo install just`); every recipe
# is one plain cargo command that you can also type yourself.

# List the recipes.
default:
    @just --list

# Run every test (the same command as .ci/run).
test:
    cargo test --release

# The main job: Fig. 5 (redrawn from data/fig5.csv; `just fig5 --scale quick` recomputes it).
fig5 *FLAGS:
    cargo run --release -- fig 5 {{FLAGS}}

# Fig. 2: renderings of Protocol 1 packings of the caption's nine shapes.
fig2 *FLAGS:
    cargo run --release -- fig 2 {{FLAGS}}

# Fig. 3: validation against Donev et al. and Jiao et al.
fig3 *FLAGS:
    cargo run --release -- fig 3 {{FLAGS}}

# Fig. 4: orientational order S2 and C4 of the Protocol 1 packings; (b, c) rendered packings.
fig4 *FLAGS:
    cargo run --release -- fig 4 {{FLAGS}}

# Fig. 6: z_J against asphericity.
fig6 *FLAGS:
    cargo run --release -- fig 6 {{FLAGS}}

# Fig. 7: phi_J against beta at fixed asphericity, and over the (A, beta) plane.
fig7 *FLAGS:
    cargo run --release -- fig 7 {{FLAGS}}

# Fig. 8: orientational order of Protocol 2 packings; (b) rendered packings of both protocols.
fig8 *FLAGS:
    cargo run --release -- fig 8 {{FLAGS}}

# Fig. 9: eigenvalues and translational fractions of the dynamical matrix.
fig9 *FLAGS:
    cargo run --release -- fig 9 {{FLAGS}}

# Fig. 10: quartic modes (Delta U along eigenmodes) and N_c against N_c^iso - N_q.
fig10 *FLAGS:
    cargo run --release -- fig 10 {{FLAGS}}

# Fig. 11: z_J of Protocol 2 packings, spectra and the N_c = N_c^iso - N_q relation.
fig11 *FLAGS:
    cargo run --release -- fig 11 {{FLAGS}}

# Fig. 12: the shape catalogue in the beta-A plane.
fig12 *FLAGS:
    cargo run --release -- fig 12 {{FLAGS}}

# Fig. 13: global against local orientational order.
fig13 *FLAGS:
    cargo run --release -- fig 13 {{FLAGS}}

# Fig. 14: distribution of the Gaussian curvature at contacts.
fig14 *FLAGS:
    cargo run --release -- fig 14 {{FLAGS}}

# Every stage that exists, then the reproduction report paper/report.md.
all *FLAGS:
    cargo run --release -- fig all {{FLAGS}}
    cargo run --release -- report

# The contact-solver stability study, drawing figures/contact_stability.png.
stability:
    cargo run --release -- contact-stability

# Criterion benchmarks.
bench:
    cargo bench

# Format the code.
fmt:
    cargo fmt

# Lint all targets; warnings are errors.
clippy:
    cargo clippy --release --all-targets -- -D warnings

#!/bin/bash
# Redraws the validation figures from the series.h5 of real runs (gnuplot, h5dump):
#   sph run designs/scenes/flume.toml --out FLUME        (plane strain, dx = 10 mm, to rest)
#   sph run designs/scenes/dam-break.toml --out DAM      (water, dx = a/40)
#   docs/validation/figures/plot.sh FLUME DAM
# Writes flume.dat, flume.png, dam-break.dat and dam-break.png next to this script.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
flume=${1:?usage: plot.sh FLUME_RUN DAM_BREAK_RUN}
dam=${2:?usage: plot.sh FLUME_RUN DAM_BREAK_RUN}
column() {  # column FILE DATASET: one value per line
  h5dump -y -w 0 -m '%.9g' -d "$2" "$1" | sed -n '/DATA {/,/}/p' | sed '1d; $d' | tr ',' '\n' |
    sed 's/ //g; /^$/d'
}
paste <(column "$flume/series.h5" /time) <(column "$flume/series.h5" /front_position) \
      <(column "$flume/series.h5" /kinetic_energy) <(column "$flume/series.h5" /potential_energy) \
      <(column "$flume/series.h5" /dissipated_energy) <(column "$flume/series.h5" /gauges/g1/depth) \
  > "$here/flume.dat"
paste <(column "$dam/series.h5" /time) <(column "$dam/series.h5" /front_position) > "$here/dam-break.dat"
cd "$here"
gnuplot <<'GP'
set terminal pngcairo size 900,380 font ",10"
set output "flume.png"
set multiplot layout 1,2
ep0 = system("head -n 1 flume.dat | awk '{print $4}'") + 0
set xlabel "t (s)"; set ylabel "energy / E_P(0)"; set key center right
set title "flume.toml, plane strain, dx = 10 mm: energies"
plot "flume.dat" u 1:($3/ep0) w l lw 2 t "E_K", "" u 1:($4/ep0) w l lw 2 t "E_P", \
     "" u 1:($5/ep0) w l lw 2 t "E_D", 0.5 w l dt 2 lc rgb "gray" t "paper: E_D = E_P(0)/2"
set ylabel "depth at the 0.8 m gauge (m)"; set title "flow depth at the gauge"; set key bottom right
plot "flume.dat" u 1:6 w l lw 2 t "computed", 0.08 w l dt 2 lc rgb "gray" t "paper: peak about 0.08 m"
unset multiplot
set terminal pngcairo size 520,400 font ",10"
set output "dam-break.png"
a = 0.146; g = 9.81
set xlabel "T = t (2g/a)^{1/2}"; set ylabel "Z = front / a"; set key top left
set title "dam break, dx = a/40"
set xrange [0:3.3]
plot "dam-break.dat" u ($1*sqrt(2*g/a)):($2/a) w l lw 2 t "computed", \
     "-" u 1:2 w p pt 7 ps 1.2 t "Koshizuka and Oka (1996)"
0.769 1.252
1.935 2.241
3.096 3.624
e
GP
echo "wrote $here/flume.png and $here/dam-break.png"

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-energy-7497530f319b.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 7497530f319b: energies'
plot 'convergence-energy-7497530f319b.dat' using 1:2 with lines title 'E_K', 'convergence-energy-7497530f319b.dat' using 1:3 with lines title 'E_P', 'convergence-energy-7497530f319b.dat' using 1:4 with lines title 'E_D'
set output 'convergence-flow-7497530f319b.png'
set ylabel 'flow rate (m3/s)'
set title 'case 7497530f319b: flow rate at each plane'
plot 'convergence-flow-7497530f319b.dat' index 0 using 1:2 with lines title 'p1', 'convergence-flow-7497530f319b.dat' index 1 using 1:2 with lines title 'p2'

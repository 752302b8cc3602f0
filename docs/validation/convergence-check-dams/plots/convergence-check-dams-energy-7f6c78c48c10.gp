set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-energy-7f6c78c48c10.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 7f6c78c48c10: energies'
plot 'convergence-check-dams-energy-7f6c78c48c10.dat' using 1:2 with lines title 'E_K', 'convergence-check-dams-energy-7f6c78c48c10.dat' using 1:3 with lines title 'E_P', 'convergence-check-dams-energy-7f6c78c48c10.dat' using 1:4 with lines title 'E_D'
set output 'convergence-check-dams-flow-7f6c78c48c10.png'
set ylabel 'flow rate (m3/s)'
set title 'case 7f6c78c48c10: flow rate at each plane'
plot 'convergence-check-dams-flow-7f6c78c48c10.dat' index 0 using 1:2 with lines title 'p1', 'convergence-check-dams-flow-7f6c78c48c10.dat' index 1 using 1:2 with lines title 'p2'

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-check-dams-energy-3c7ee08e3f3b.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 3c7ee08e3f3b: energies'
plot 'convergence-check-dams-energy-3c7ee08e3f3b.dat' using 1:2 with lines title 'E_K', 'convergence-check-dams-energy-3c7ee08e3f3b.dat' using 1:3 with lines title 'E_P', 'convergence-check-dams-energy-3c7ee08e3f3b.dat' using 1:4 with lines title 'E_D'
set output 'convergence-check-dams-flow-3c7ee08e3f3b.png'
set ylabel 'flow rate (m3/s)'
set title 'case 3c7ee08e3f3b: flow rate at each plane'
plot 'convergence-check-dams-flow-3c7ee08e3f3b.dat' index 0 using 1:2 with lines title 'p1', 'convergence-check-dams-flow-3c7ee08e3f3b.dat' index 1 using 1:2 with lines title 'p2'

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'convergence-energy-8f7e8e360bd1.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case 8f7e8e360bd1: energies'
plot 'convergence-energy-8f7e8e360bd1.dat' using 1:2 with lines title 'E_K', 'convergence-energy-8f7e8e360bd1.dat' using 1:3 with lines title 'E_P', 'convergence-energy-8f7e8e360bd1.dat' using 1:4 with lines title 'E_D'
set output 'convergence-flow-8f7e8e360bd1.png'
set ylabel 'flow rate (m3/s)'
set title 'case 8f7e8e360bd1: flow rate at each plane'
plot 'convergence-flow-8f7e8e360bd1.dat' index 0 using 1:2 with lines title 'p1', 'convergence-flow-8f7e8e360bd1.dat' index 1 using 1:2 with lines title 'p2'

set terminal png size 900,500 font ',10' noenhanced
set grid
set key outside right top vertical box samplen 2
set output 'baffle-height-energy-d797185c5fd1.png'
set xlabel 'time (s)'
set ylabel 'energy (J)'
set title 'case d797185c5fd1: energies'
plot 'baffle-height-energy-d797185c5fd1.dat' using 1:2 with lines title 'E_K', 'baffle-height-energy-d797185c5fd1.dat' using 1:3 with lines title 'E_P', 'baffle-height-energy-d797185c5fd1.dat' using 1:4 with lines title 'E_D'
set output 'baffle-height-flow-d797185c5fd1.png'
set ylabel 'flow rate (m3/s)'
set title 'case d797185c5fd1: flow rate at each plane'
plot 'baffle-height-flow-d797185c5fd1.dat' index 0 using 1:2 with lines title 'p1', 'baffle-height-flow-d797185c5fd1.dat' index 1 using 1:2 with lines title 'p2'
